# `tae cluster cluster=local`: the cells as processes on this machine, two at a time.
defaults:
  - cpu
  - _self_

executor: local
jobs: 2
