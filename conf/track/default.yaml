# `tae track`: OPE runs of ${tracker} with ${enhancer} on ${dataset}.
mode: auto             # offline: read `tae enhance` frames | online: enhance live | auto: online where the
                       # tracker has the crop hook (LPAT's crops), else offline (ignored for enhancer=none)
enhance_at: auto       # online hook: frame | crops | search_region | auto (crops where the tracker has the hook, else frame)
search_region:         # enhance_at=search_region: the search square around the previous box, at the training crop's scale
  crop_size: ${train.data.crop_size}
  context: ${train.data.context}
  outside: keep        # keep | region_curve (the rest of the frame through the region's global tone curve)
split: test            # split of the prepared benchmark (all = every sequence)
frames: low            # low: the benchmark's frames | a paired rendering of the index, tracked as it is (enhancer=none):
                       # high (NightSynth's daylight rendering; results .../<tracker>/clean) or low2 (its second exposure; .../low2)
sequences: null        # optional list of sequence names to restrict the run
n_jobs: 1              # worker processes (one sequence each at a time)
isolate: true          # run sequences in worker processes even with n_jobs=1 (a native crash fails one sequence)
torch_threads: null    # threads per worker; null = tae.jobs.worker_threads (CPUs / n_jobs), each input size tuned to 1 where faster
runtime: torch         # online enhancer's forward pass: torch | onnxruntime | auto (ONNX Runtime per crop size where faster; CPU)
onnx_cache: ${paths.models}/onnx_cache  # ONNX graphs of runtime=onnxruntime|auto, one per enhancer and size
device: cpu            # where an online enhancer runs (cpu, cuda, cuda:1)
channel_order: rgb     # what the enhancer sees: rgb | bgr (reproduces harnesses that fed BGR)
diagnostics: true      # enhance_at=crops: measure each enhanced crop against the ground truth (TAG, noise, O IoU, M)
diagnostics_every: 1   # ... the template and the search crop of every k-th frame (k > 1: less cost, fewer crops)
force: false           # redo finished sequences
label: null            # enhancer folder name (default: enhancer.name)
mlflow: true           # log fps metrics (track/<benchmark>/<tracker>/<enhancer>/...) and summary.json to MLflow
