# OpenCV csrt (contrib build, legacy API: float boxes in and out; see tae.trackers.opencv).
_target_: tae.trackers.make_tracker
name: csrt
api: legacy          # legacy | new (csrt, kcf, mil only; new rounds the init box)
seed: ${seed}
