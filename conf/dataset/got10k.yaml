# GOT-10k (Huang et al., TPAMI 2021): the daytime training set of the pysot-family trackers,
# 9,335 train and 180 val sequences in train/GOT-10k_Train_NNNNNN/ (frames, groundtruth.txt,
# absence.label, cover.label) and val/. Each subset is a split. `tae train-tracker dataset=got10k
# train_tracker.frames=low` trains on it (docs/trackers.md).
name: got10k
format: got10k
root: data/raw/GOT-10k
subsets: [train, val]      # train | val
sequences: null            # a list of sequence names to index only those (all when null)
check_published_counts: true   # warn where a subset's size differs from the published 9,335 / 180
