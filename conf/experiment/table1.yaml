# @package _global_
# Table 1: trackers with and without TAE on every benchmark. On real data:
#   tae compose --pipeline pipelines/table1 budget=paper trainer=gpu 'pipeline.benchmarks=[darksot,uavdark135]' \
#     pipeline.train_benchmark=darksot datasets.darksot.root=/data/DarkSOT datasets.uavdark135.root=/data/UAVDark135
# On NightSynth, LPAT is the one `tae train-tracker` trains by day. The paper's five deep trackers are
# registered (conf/pipeline/default.yaml); on real data give their checkpoints and list them:
#   'pipeline.trackers=[lpat,siamapn_pp,prl,ostrack,ortrack]' 'pipeline.trained_trackers=[]' \
#     trackers.lpat.weights=/w/general_model.pth \
#     trackers.siamapn_pp.weights=/w/general++.pth trackers.prl.weights=/w/best.pth \
#     trackers.ostrack.weights=/w/OSTrack_ep0300.pth.tar trackers.ortrack.weights=/w/ORTrack_ep0300.pth.tar
# track.mode=auto enhances their template and search crops online (the vision4robotics integration
# point) and reads the offline-enhanced frames for the OpenCV trackers (docs/reference/deep-trackers.md).
pipeline:
  trained_enhancers: []
  enhancers: [tae]
  trackers: [lpat, kcf, csrt, mosse, medianflow, mil]

report:
  tables:
    - name: table1
      layout: tracker_pairs
      enhancer: tae
      caption: Trackers with and without TAE (AUC, precision, normalized precision; Δ in points).
