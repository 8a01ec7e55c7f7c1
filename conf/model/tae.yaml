# The model `tae train` trains: the TAE enhancer options of conf/enhancer/tae.yaml (one source).
defaults:
  - /enhancer/tae@_here_
  - _self_
