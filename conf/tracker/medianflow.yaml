# OpenCV medianflow (contrib build, legacy API: float boxes in and out; see tae.trackers.opencv).
_target_: tae.trackers.make_tracker
name: medianflow
api: legacy
seed: ${seed}
