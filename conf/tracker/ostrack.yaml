# OSTrack (botaoye/OSTrack, ViT-B/16 with candidate elimination), ported in tae.trackers.ostrack.
# weights: the authors' OSTrack_ep0300.pth.tar of the chosen config (not shipped; docs/reference/ostrack-family.md).
_target_: tae.trackers.make_tracker
name: ostrack
weights: null          # path to OSTrack_ep0300.pth.tar of vitb_256_mae_ce_32x4_ep300 (or of the 384 config)
config: 256            # 256: vitb_256_mae_ce (template 128, search 256) | 384: vitb_384_mae_ce (192, 384)
device: cpu            # cpu | cuda | cuda:1
# official test-time hyper-parameters (experiments/ostrack/<config>.yaml, TEST section)
search_factor: null    # TEST.SEARCH_FACTOR; null: the config's (4.0 for 256, 5.0 for 384)
template_factor: 2.0   # TEST.TEMPLATE_FACTOR
