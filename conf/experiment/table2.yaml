# @package _global_
# Table 2: one tracker with each of the nine enhancers and TAE, all self-trained on the train split
# with their published losses. For the authors' released weights instead, point each at its file,
# e.g. `enhancers.sci.weights=/weights/SCI/medium.pt` and drop it from pipeline.trained_enhancers.
# The paper's tracker is LPAT ("LAPT"), first here: on NightSynth the one `tae train-tracker` trains by day;
# on real data `'pipeline.trained_trackers=[]' trackers.lpat.weights=/w/general_model.pth` runs the authors'
# release, each enhancer in its crops (track.mode=auto).
enhancers:
  ruas: {weights: "${paths.models}/ruas/last.ckpt", options_from_checkpoint: true}
  pairlie: {weights: "${paths.models}/pairlie/last.ckpt", options_from_checkpoint: true}
  sci: {weights: "${paths.models}/sci/last.ckpt", options_from_checkpoint: true}
  ldenhancer: {weights: "${paths.models}/ldenhancer/last.ckpt", options_from_checkpoint: true}
  sct: {weights: "${paths.models}/sct/last.ckpt", options_from_checkpoint: true}
  darklighter: {weights: "${paths.models}/darklighter/last.ckpt", options_from_checkpoint: true}
  highlightnet: {weights: "${paths.models}/highlightnet/last.ckpt", options_from_checkpoint: true}
  hvi_cidnet: {weights: "${paths.models}/hvi_cidnet/last.ckpt", options_from_checkpoint: true}
  darkir: {weights: "${paths.models}/darkir/last.ckpt", options_from_checkpoint: true}

pipeline:
  trained_enhancers: [ruas, pairlie, sci, ldenhancer, sct, darklighter, highlightnet, hvi_cidnet, darkir]
  enhancers: [ruas, pairlie, sci, ldenhancer, sct, darklighter, highlightnet, hvi_cidnet, darkir, tae]
  trackers: [lpat, csrt]

report:
  tables:
    - name: table2
      layout: enhancer_rows
      enhancers: [ruas, pairlie, sci, ldenhancer, sct, darklighter, highlightnet, hvi_cidnet, darkir, tae]
      metrics: [auc, norm_precision]
      row_header: Method
      caption: Enhancers in front of one tracker (Δ in points against the tracker alone).
