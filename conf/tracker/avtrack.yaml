# AVTrack-DeiT (wuyou3474/AVTrack, DeiT-Tiny with adaptive blocks), ported in tae.trackers.avtrack.
# weights: the authors' AVTrack_ep0300.pth.tar (not shipped; docs/reference/ostrack-family.md).
_target_: tae.trackers.make_tracker
name: avtrack
weights: null          # path to AVTrack_ep0300.pth.tar of deit_tiny_patch16_224
attention: manual      # manual: the authors' env (torch 1.10: softmax + 0.1 attn^2) | fused: timm's SDPA branch on torch >= 2
device: cpu            # cpu | cuda | cuda:1
# official test-time hyper-parameters (experiments/avtrack/deit_tiny_patch16_224.yaml, TEST section)
search_factor: 4.0     # TEST.SEARCH_FACTOR
template_factor: 2.0   # TEST.TEMPLATE_FACTOR
