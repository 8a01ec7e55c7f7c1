# PRL-Track (vision4robotics/PRL-Track), ported in tae.trackers.prl.
# weights: the authors' best.pth (not shipped; docs/reference/deep-trackers.md says where it is published).
_target_: tae.trackers.make_tracker
name: prl
weights: null            # path to best.pth
device: cpu              # cpu | cuda | cuda:1
# official hyper-parameters (experiments/config.yaml over pysot/core/config.py)
exemplar_size: 127       # TRACK.EXEMPLAR_SIZE
instance_size: 287       # TRACK.INSTANCE_SIZE
context_amount: 0.5      # TRACK.CONTEXT_AMOUNT
stride: 16               # ANCHOR.STRIDE (cell spacing of the 11x11 map)
score_size: 11           # TRAIN.OUTPUT_SIZE
search_size: 287         # TRAIN.SEARCH_SIZE (centres the cell grid in generate_anchor)
penalty_k: 0.08          # TRACK.PENALTY_K
window_influence: 0.42   # TRACK.WINDOW_INFLUENCE
lr: 0.30                 # TRACK.LR
w2: 1.0                  # TRACK.w2 (softmax cls1)
w3: 1.0                  # TRACK.w3 (raw cls2)
