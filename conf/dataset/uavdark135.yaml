# UAVDark135 (Li et al., "All-Day Object Tracking for UAV", TMC 2022): 135 night sequences,
# 125,466 frames, 1920x1080, 30 fps, all test. Either published layout is found under `root`:
#   Sequences/<seq>/00001.jpg + anno_revise/<seq>.txt   (pytracking copies; anno_revise preferred)
#   data_seq/<seq>/00001.jpg  + anno/<seq>.txt          (pysot-toolkit copies)
# directly or under UAVDark135_TSP_out/. Attribute files att/<seq>.txt (VC FM LR OCC IV, 0/1) are
# read when att/ exists.
name: uavdark135
format: uavdark135
root: data/raw/UAVDark135
sequences: null  # a list of sequence names to index only those (all when null)
