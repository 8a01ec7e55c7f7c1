# ORTrack (wuyou3474/ORTrack, DeiT-Tiny; ORTrack-D: its 6-block distilled student), ported in tae.trackers.ortrack.
# weights: the authors' ORTrack_ep0300.pth.tar (not shipped; docs/reference/ostrack-family.md, also on the
# missing official-output recording). Results made with the official code load through the importer instead:
# tracker=external tracker.label=ORTrack tracker.results_dir=...
_target_: tae.trackers.make_tracker
name: ortrack
weights: null          # path to ORTrack_ep0300.pth.tar of the chosen variant
variant: deit          # deit: ORTrack-DeiT (deit_tiny_patch16_224) | deit_distilled: ORTrack-D (deit_tiny_distilled_patch16_224, 6 blocks)
attention: manual      # manual: the authors' env (torch 1.10) | fused: timm's SDPA branch on torch >= 2
device: cpu            # cpu | cuda | cuda:1
# official test-time hyper-parameters (experiments/ortrack/<config>.yaml, TEST section)
search_factor: 4.0     # TEST.SEARCH_FACTOR
template_factor: 2.0   # TEST.TEMPLATE_FACTOR
