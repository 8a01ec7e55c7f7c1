# OpenCV mosse (contrib build, legacy API: float boxes in and out; see tae.trackers.opencv).
_target_: tae.trackers.make_tracker
name: mosse
api: legacy
seed: ${seed}
