# TAE (paper §2; docs/reference/tae.md, choices in docs/explanation/tae-design.md). weights: a `tae train` checkpoint,
# e.g. models/tae/last.ckpt. Table 3 switches: Baseline = target_aware false + multi_curve false,
# +TA = target_aware only, +TA+MC = both (the full TAE). conf/model/tae.yaml (training) reuses this file.
_target_: tae.enhancers.load_enhancer
name: tae
weights: null
# highlightnet: F = HighlightNet's range-mask trunk (docs/reference/tae.md; Baseline = HighlightNet itself);
# unet: the 228k-parameter U-Net/FPN (conf/model/tae_unet.yaml restores that model as first built)
backbone: highlightnet
target_aware: true
multi_curve: true
seed: 0              # initial weights of the HighlightNet parts
features_init: kaiming   # highlightnet trunk: kaiming (He-normal) | official (N(0, 0.02), as HighlightNet; F starts ~constant)
enc_channels: [16, 32, 48, 64, 64]
decoder_channels: 32
feat_channels: 16
mask_hidden: 8
mask_stride: 2       # f_CNN's first conv strided, logits upsampled (1/4 of the cost)
mask_floor: 0.0      # M = floor + (1 - floor)·M: with mask_weighted, the background gets `floor` of the fused enhancement
feature_scale: 1     # F, O and M on the input downscaled by this, upsampled back (as Zero-DCE++'s scale_factor; not in the paper; the Baseline ignores it)
objectness_pool: 4   # highlightnet: the objectness head's context branch works at 1/4 resolution
objectness_width: 32
objectness_dilations: [1, 2, 4]  # highlightnet: the context branch's 3x3 convs (receptive field (1 + 2·Σ) x pool px = 60)
objectness_norm: true  # highlightnet: one-group GroupNorm after each conv of the objectness head's context branch
objectness_rgb: true   # highlightnet: the objectness head reads cat(I, F) (the trunk itself sees only the grey image)
alpha_range: [0.2, 0.3]  # the Gamma curve's base α_c (γ = α^M ∈ [α, 1]): HighlightNet's g ∈ [0.2, 0.3]; α near 0.05 crushes the target's contrast
alpha_init: 0.25
gamma_eps: 1.0e-3
log_k: 10.0
sig_k: 10.0
sig_center: 0.5
gpp_input: 64
gpp_bias_init: null
gpp_temperature: 1.0 # softmax(logits / T): T > 1 slows the fusion weights' saturation
gpp_max_weight: 0.9  # no curve takes more than this share of the fusion (tanh bound on the logits); null: unbounded
lambda_loc: 1.0      # Table 4 sweeps 0, 0.5, 1.0, 1.5, 2.0
lambda_exp: 1.0
lambda_col: 0.2
lambda_tv: 0.1
lambda_spa: 0.0      # not in the paper's loss; off
exp_patch: 16
exp_level: 0.6
tv_on: mask          # mask | gamma_map | output
# Our choice where the paper is silent (docs/explanation/tae-design.md, tae.enhancers.tae docstring):
# objectness: M = O ⊙ f_CNN(concat(O, F)) with O detached, so M ≤ O;
# none: the paper's literal M = f_CNN(concat(O, F)), which the paper's loss drives to M = 1 everywhere
# (NightSynth, budget=cpu: M in/out 1.00/1.00, docs/measurements/tae-ablation.md). Ignored without target_aware.
mask_gating: objectness
# mask_weighted: Y = I + M ⊙ (Σ_k w_k C_k(I) − I) (our reading of Eq. 8, docs/explanation/tae-design.md);
# weighted_sum: the paper's literal Y = Σ_k w_k C_k(I) (with mask_gating none: literal Eq. 4 and 8)
fusion: mask_weighted
objectness_prior: 0.01    # objectness head's last bias = logit(0.01) (RetinaNet prior init); null: PyTorch default
