# LPAT (vision4robotics/LPAT; the paper's "LAPT"), ported in tae.trackers.lpat.
# weights: the authors' general_model.pth (not shipped; docs/reference/deep-trackers.md says where it is published).
_target_: tae.trackers.make_tracker
name: lpat
weights: null            # path to general_model.pth, or a `tae train-tracker` models/<run>/last.ckpt
device: cpu              # cpu | cuda | cuda:1
options_from_checkpoint: true  # a tae train-tracker checkpoint gives the network size it was trained at
# network size (null: from the checkpoint, else the official value)
backbone_width: null     # AlexNet channel multiplier (official 1.0)
head_channels: null      # head width (official 192)
embed_channels: null     # correction-path width (official 512)
# official hyper-parameters (experiments/config.yaml over pysot/core/config.py)
exemplar_size: 127       # TRACK.EXEMPLAR_SIZE
instance_size: 287       # TRACK.INSTANCE_SIZE
context_amount: 0.5      # TRACK.CONTEXT_AMOUNT
stride: 16               # ANCHOR.STRIDE (cell spacing of the 11x11 map)
score_size: 11           # TRAIN.OUTPUT_SIZE
search_size: 287         # TRAIN.SEARCH_SIZE (centres the cell grid in generate_anchor)
penalty_k: 0.385         # TRACK.PENALTY_K
window_influence: 0.205  # TRACK.WINDOW_INFLUENCE
lr: 0.285                # TRACK.LR
w2: 1.0                  # TRACK.w2 (softmax cls2; config.py default 1.0)
w3: 1.0                  # TRACK.w3 (raw cls3; config.py default 1.6, the yaml sets 1.0)
