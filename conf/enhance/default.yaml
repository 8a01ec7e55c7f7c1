# `tae enhance`: every frame of a split enhanced once by ${enhancer}, written as lossless PNG.
split: test
sequences: null
n_jobs: 1
isolate: true          # run sequences in worker processes even with n_jobs=1 (a native crash fails one sequence)
torch_threads: null
device: cpu
channel_order: rgb
batch_size: 1          # frames per forward pass (1 keeps offline == online bit-exact for any net)
force: false
label: null
mlflow: true           # log enhance/<benchmark>/<enhancer>/{fps,frames,failed} to MLflow
