# OpenCV tld (contrib build, legacy API: float boxes in and out; see tae.trackers.opencv).
_target_: tae.trackers.make_tracker
name: tld
api: legacy
seed: ${seed}
