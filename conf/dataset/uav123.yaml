# UAV123-style sequence folders: <seq>/img/*.jpg (or imgs/) + <seq>/groundtruth_rect.txt
# (+ <seq>/attributes.txt with 12 0/1 flags in the order below). The official UAV123 archive
# (data_seq/UAV123 + anno/UAV123 with frame ranges in configSeqs.m) is read through its
# pysot-toolkit UAV123.json instead: dataset=pysot_json.
name: uav123
format: sequence_folders
root: data/raw/UAV123
attribute_names: [SV, ARC, LR, FM, FOC, POC, OV, BC, IV, VC, CM, SOB]
default_split: test
sequences: null  # a list of sequence names to index only those (all when null)
