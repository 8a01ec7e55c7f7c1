# SiamAPN++ (vision4robotics/SiamAPN, folder SiamAPN++), ported in tae.trackers.siamapn_pp.
# weights: the authors' general++.pth (not shipped; docs/reference/deep-trackers.md says where it is published).
_target_: tae.trackers.make_tracker
name: siamapn_pp
weights: null            # path to general++.pth
device: cpu              # cpu | cuda | cuda:1
# official hyper-parameters (SiamAPN++/experiments/config.yaml over pysot/core/config_adapn.py)
exemplar_size: 127       # TRACK.EXEMPLAR_SIZE
instance_size: 287       # TRACK.INSTANCE_SIZE
context_amount: 0.5      # TRACK.CONTEXT_AMOUNT
stride: 8                # ANCHOR.STRIDE
penalty_k: 0.079         # TRACK.PENALTY_K
window_influence: 0.44   # TRACK.WINDOW_INFLUENCE
lr: 0.31                 # TRACK.LR
w1: 1.2                  # TRACK.w1 (softmax cls1)
w2: 1.3                  # TRACK.w2 (softmax cls2)
w3: 1.1                  # TRACK.w3 (raw cls3)
