# `tae enhance`: every frame of a split enhanced once by ${enhancer}, written as lossless PNG.
split: test                # split of the prepared benchmark (all = every sequence)
sequences: null            # optional list of sequence names to restrict the run
n_jobs: 1                  # worker processes (one sequence each at a time)
isolate: true          # run sequences in worker processes even with n_jobs=1 (a native crash fails one sequence)
torch_threads: null        # threads per worker; null = tae.jobs.worker_threads (CPUs / n_jobs), each input size tuned to 1 where faster
runtime: torch             # forward pass: torch | onnxruntime | auto (ONNX Runtime per frame size where measured faster; CPU)
onnx_cache: ${paths.models}/onnx_cache  # ONNX graphs of runtime=onnxruntime|auto, one per enhancer and size
device: cpu                # where the enhancer runs (cpu, cuda, cuda:1)
channel_order: rgb         # what the enhancer sees: rgb | bgr (reproduces harnesses that fed BGR)
batch_size: 1          # frames per forward pass (1 keeps offline == online bit-exact for any net at a fixed torch_threads)
force: false               # redo finished sequences (and replace frames made with other settings)
label: null                # enhancer folder name (default: enhancer.name)
mlflow: true           # log enhance/<benchmark>/<enhancer>/{fps,frames,failed} to MLflow
