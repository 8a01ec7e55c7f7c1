# `tae report`: the paper's tables (layouts in tae.reporting.report), figures and display names.
labels:
  none: ""
  gamma: Gamma
  he: HE
  clahe: CLAHE
  zero_dce_pp: Zero-DCE++
  ruas: RUAS
  pairlie: PairLIE
  sci: SCI
  ldenhancer: LDEnhancer
  sct: SCT
  darklighter: DarkLighter
  highlightnet: HighlightNet
  hvi_cidnet: HVI-CIDNet
  darkir: DarkIR
  tae: TAE
  tae_baseline: HighlightNet   # TAE's Baseline, trained as TAE is (Table 3 labels it Baseline)
  clean: daylight   # the `clean` row: NightSynth's daylight rendering of the test frames
tracker_labels:
  static: Static box
  lpat: LPAT
  kcf: KCF
  csrt: CSRT
  mosse: MOSSE
  medianflow: MedianFlow
  tld: TLD
  boosting: Boosting
  mil: MIL
tables:
  - name: table1
    layout: tracker_pairs
    enhancer: tae
    caption: Trackers with and without TAE (AUC, precision, normalized precision; Δ in points).
  - name: table2
    layout: enhancer_rows
    enhancers: [gamma, clahe, zero_dce_pp, tae_baseline, tae]
    metrics: [auc, norm_precision]
    row_header: Method
    caption: Enhancers in front of the first tracker (LPAT, in its crops; HighlightNet = TAE's Baseline, trained as TAE is).
clean_table:             # after `tables`, on the benchmarks of pipeline.clean_in_use (none: no table); null: never
  name: clean
  layout: tracker_pairs
  enhancer: clean
  caption: Each tracker on the night test frames and on NightSynth's daylight rendering of the same frames (+daylight); Δ = daylight − night, what night costs.
figures:
  enhancer: tae          # solid boxes / "+TAE" curves in Fig. 3 and 4
  tracker: null          # per-enhancer and per-attribute plots use this tracker (null: the first)
  qualitative:
    sequences: 3
    frames: 4
    display_gamma: 0.5   # display-only brightening of the night frames in Fig. 4
