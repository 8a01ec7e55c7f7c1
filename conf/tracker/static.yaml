# The frame-1 box held on every frame: the tracker that does nothing, read against every other
# (tae.trackers.static). It reads no frames, so it runs with enhancer=none only.
_target_: tae.trackers.make_tracker
name: static
