"""What models, losses, enhancers and trackers all build on: checkpoint reading and strict loading
(``checkpoints``), the DCE-Net trunk of Zero-DCE++ and HighlightNet (``dce``), seeded initial
weights (``init``). It imports nothing of ``tae`` above ``tae.errors``, so every package that needs
these imports downward."""
