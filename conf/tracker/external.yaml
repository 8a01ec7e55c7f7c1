# Results produced elsewhere (pysot, pytracking/OSTrack, got10k); see tae.trackers.external.
_target_: tae.trackers.make_tracker
name: external
results_dir: ???       # folder holding <seq>.txt (or <seq>/<seq>_001.txt)
label: external        # tracker folder name in our results, e.g. SiamAPN++
enhancer_label: none   # the enhancer the files were made with (run with enhancer=none)
first_frame: keep      # keep line 1 as written | gt: replace it by the ground truth
