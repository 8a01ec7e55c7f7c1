# OPE scoring (`tae evaluate`, `tae ope`): the toolkit preset and the statistics beyond it.
protocol: v4r          # pysot | v4r | got10k-otb | got10k-uav123 | pytracking | otb-matlab
rules: {}              # individual rule switches overriding the preset (docs/reference/ope.md, "Presets")
split: test                # split of the prepared benchmark that is scored
n_bootstrap: 1000          # bootstrap resamples of the sequences for the intervals (0: none)
seed: 0                    # seed of the bootstrap
