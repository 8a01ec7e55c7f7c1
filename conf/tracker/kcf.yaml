# OpenCV kcf (contrib build, legacy API: float boxes in and out; see tae.trackers.opencv).
_target_: tae.trackers.make_tracker
name: kcf
api: legacy          # legacy | new (csrt, kcf, mil only; new rounds the init box)
seed: ${seed}
