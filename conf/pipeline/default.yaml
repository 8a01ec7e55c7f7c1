# @package _global_
# The embedded default study (`dvc repro`): NightSynth, TAE and Zero-DCE++ trained on CPU, four
# enhancers and the plain tracker; LPAT trained on NightSynth's daylight frames (`tae train-tracker`)
# and three OpenCV trackers, also on the daylight rendering of the test split (the `clean` row), read
# against the static box (the frame-1 box held). The registries `datasets`, `models`, `enhancers`
# and `trackers` hold the configs the DVC matrix stages select by name
# (`tae <stage> --params params.yaml enhancer=tae` picks `enhancers.tae`). Every benchmark, enhancer
# and tracker of conf/ is registered, so adding one to the study is one override, e.g.
# `'pipeline.benchmarks=[synth,uavdark135]' datasets.uavdark135.root=/data/UAVDark135`.
defaults:
  - /dataset@datasets.synth: synth
  - /dataset@datasets.darksot: darksot
  - /dataset@datasets.uavdark135: uavdark135
  - /dataset@datasets.darktrack2021: darktrack2021
  - /dataset@datasets.nat2021: nat2021
  - /dataset@datasets.nat2021l: nat2021l
  - /dataset@datasets.uav123: uav123
  - /dataset@datasets.otb: otb
  - /dataset@datasets.got10k: got10k
  - /dataset@datasets.stills: stills
  - /enhancer@enhancers.none: none
  - /enhancer@enhancers.gamma: gamma
  - /enhancer@enhancers.he: he
  - /enhancer@enhancers.clahe: clahe
  - /enhancer@enhancers.zero_dce_pp: zero_dce_pp
  - /enhancer@enhancers.ruas: ruas
  - /enhancer@enhancers.pairlie: pairlie
  - /enhancer@enhancers.sci: sci
  - /enhancer@enhancers.ldenhancer: ldenhancer
  - /enhancer@enhancers.sct: sct
  - /enhancer@enhancers.darklighter: darklighter
  - /enhancer@enhancers.highlightnet: highlightnet
  - /enhancer@enhancers.hvi_cidnet: hvi_cidnet
  - /enhancer@enhancers.darkir: darkir
  - /tracker@trackers.static: static
  - /tracker@trackers.kcf: kcf
  - /tracker@trackers.csrt: csrt
  - /tracker@trackers.mosse: mosse
  - /tracker@trackers.medianflow: medianflow
  - /tracker@trackers.mil: mil
  - /tracker@trackers.tld: tld
  - /tracker@trackers.boosting: boosting
  - /tracker@trackers.lpat: lpat
  - /tracker@trackers.siamapn_pp: siamapn_pp
  - /tracker@trackers.prl: prl
  - /tracker@trackers.ostrack: ostrack
  - /tracker@trackers.ortrack: ortrack
  - /tracker@trackers.avtrack: avtrack
  - /enhancer@models.tae_baseline: tae
  - _self_

datasets:
  synth:
    root: ${paths.prepared}/synth/frames   # inside the prepare stage's output, so DVC tracks it

# TAE as `tae train` trains it: `model` (so `dvc exp run -S model.target_aware=false` retrains it), and
# its Baseline (Table 3's first row: HighlightNet itself, its loss included, trained as TAE is), which is
# the HighlightNet row of the embedded Table 2.
models:
  tae: ${model}
  tae_baseline: {target_aware: false, multi_curve: false}

# Trained trackers load the checkpoint `tae train-tracker` writes (with real data, the authors' release:
# trackers.lpat.weights=/w/general_model.pth and pipeline.trained_trackers=[]).
trackers:
  lpat:
    weights: ${paths.models}/lpat/last.ckpt

# Trained enhancers load the checkpoints the pipeline trains, with the options they were trained with.
enhancers:
  zero_dce_pp:
    weights: ${paths.models}/zero_dce_pp/last.ckpt
    options_from_checkpoint: true
  tae:
    _target_: tae.enhancers.load_enhancer
    name: tae
    weights: ${paths.models}/tae/last.ckpt
    options_from_checkpoint: true
  tae_baseline: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_baseline/last.ckpt", options_from_checkpoint: true}

pipeline:
  benchmarks: [synth]          # prepared, enhanced, tracked and scored
  train_benchmark: synth       # the train split TAE and the baselines learn from
  models: [tae_baseline, tae]  # TAE variants trained by `tae train` (keys of `models`)
  trained_enhancers: [zero_dce_pp]   # baselines self-trained by `tae train-enhancer` (keys of `enhancers`)
  enhancers: [gamma, clahe, zero_dce_pp, tae_baseline, tae]   # run in front of every tracker (keys of `enhancers`)
  baseline_enhancer: none      # the plain tracker every Δ is measured against
  trackers: [lpat, kcf, csrt, mosse]   # keys of `trackers`
  trained_trackers: [lpat]     # trained by `tae train-tracker` on train_benchmark (keys of `trackers`)
  reference_tracker: static    # the frame-1 box held (no enhancer): the first row of every table
  clean_benchmarks: [synth]    # benchmarks with a daylight rendering of their frames: a `clean` row per tracker
  # Derived, not to be set: the enhancers this pipeline trains (enhanced after their training
  # stage, depending on models/<name>) and the others (enhanced with the weights they are given);
  # likewise the trackers; the benchmarks tracked by day.
  trained_in_use: ${tae.among:${pipeline.enhancers},${pipeline.models},${pipeline.trained_enhancers}}
  untrained_in_use: ${tae.not_among:${pipeline.enhancers},${pipeline.models},${pipeline.trained_enhancers}}
  trained_trackers_in_use: ${tae.among:${pipeline.trackers},${pipeline.trained_trackers}}
  untrained_trackers_in_use: ${tae.not_among:${pipeline.trackers},${pipeline.trained_trackers}}
  clean_in_use: ${tae.among:${pipeline.benchmarks},${pipeline.clean_benchmarks}}

# Both cores of a laptop: sequences in two processes (results do not depend on the count).
enhance:
  n_jobs: 2
track:
  n_jobs: 2
