# OTB-style sequence folders: <seq>/img/0001.jpg + <seq>/groundtruth_rect.txt (comma, tab or space).
name: otb
format: sequence_folders
root: data/raw/OTB100
default_split: test
sequences: null  # a list of sequence names to index only those (all when null)
