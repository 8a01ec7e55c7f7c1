# The study as one DAG. The root runs the embedded default (NightSynth, CPU); each paper pipeline
# pipelines/<name>/dvc.yaml is this same file (a symlink) run with its own params.yaml, so every
# experiment has one definition. Paths are relative to the dvc.yaml being run; ${paths.code} is
# the repository root seen from there. Edit conf/, then `tae compose` (or `dvc exp run`).
stages:
  prepare:
    matrix:
      benchmark: ${pipeline.benchmarks}
    cmd: tae prepare --params params.yaml dataset=${item.benchmark}
    deps:
      - ${paths.code}/src/tae/data
    params:
      - datasets.${item.benchmark}
    outs:
      - ${paths.prepared}/${item.benchmark}

  train:
    matrix:
      model: ${pipeline.models}
    cmd: >-
      tae train --params params.yaml dataset=${pipeline.train_benchmark} model=${item.model}
      train.run_name=${item.model} train.out_dir=${paths.models}/${item.model}
      train.metrics_file=${paths.metrics}/train/${item.model}.json
    deps:
      - ${paths.prepared}/${pipeline.train_benchmark}
      - ${paths.code}/src/tae/models
      - ${paths.code}/src/tae/training
      - ${paths.code}/src/tae/enhancers/tae.py
      - ${paths.code}/src/tae/enhancers/highlightnet.py   # TAE's Baseline and trunk
      - ${paths.code}/src/tae/nn                         # checkpoints, the DCE-Net trunk, seeded init
      - ${paths.code}/src/tae/enhancers/_transformer.py
    params:
      - models.${item.model}
      - train
      - trainer
      - seed
    outs:
      - ${paths.models}/${item.model}
      - ${paths.metrics}/train/${item.model}.json:
          cache: false

  train_enhancer:
    matrix:
      enhancer: ${pipeline.trained_enhancers}
    cmd: >-
      tae train-enhancer --params params.yaml dataset=${pipeline.train_benchmark} enhancer=${item.enhancer}
      train_enhancer.run_name=${item.enhancer} train_enhancer.out_dir=${paths.models}/${item.enhancer}
      train_enhancer.metrics_file=${paths.metrics}/train/${item.enhancer}.json
    deps:
      - ${paths.prepared}/${pipeline.train_benchmark}
      - ${paths.code}/src/tae/training
      - ${paths.code}/src/tae/enhancers
    params:
      - train
      - train_enhancer
      - trainer
      - seed
    outs:
      - ${paths.models}/${item.enhancer}
      - ${paths.metrics}/train/${item.enhancer}.json:
          cache: false

  train_tracker:
    matrix:
      tracker: ${pipeline.trained_trackers_in_use}
    cmd: >-
      tae train-tracker --params params.yaml dataset=${pipeline.train_benchmark} tracker=${item.tracker}
      train_tracker.run_name=${item.tracker} train_tracker.out_dir=${paths.models}/${item.tracker}
      train_tracker.metrics_file=${paths.metrics}/train/${item.tracker}.json
    deps:
      - ${paths.prepared}/${pipeline.train_benchmark}
      - ${paths.code}/src/tae/training
      - ${paths.code}/src/tae/trackers
    params:
      - train_tracker
      - trainer
      - seed
    outs:
      - ${paths.models}/${item.tracker}
      - ${paths.metrics}/train/${item.tracker}.json:
          cache: false

  enhance:
    matrix:
      benchmark: ${pipeline.benchmarks}
      enhancer: ${pipeline.untrained_in_use}
    cmd: >-
      tae enhance --params params.yaml dataset=${item.benchmark} enhancer=${item.enhancer}
      enhance.label=${item.enhancer}
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.code}/src/tae/enhancers
    params:
      - enhancers.${item.enhancer}
      - enhance
    outs:
      - ${paths.data}/enhanced/${item.benchmark}/${item.enhancer}

  enhance_trained:
    matrix:
      benchmark: ${pipeline.benchmarks}
      enhancer: ${pipeline.trained_in_use}
    cmd: >-
      tae enhance --params params.yaml dataset=${item.benchmark} enhancer=${item.enhancer}
      enhance.label=${item.enhancer}
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.models}/${item.enhancer}
      - ${paths.code}/src/tae/enhancers
    params:
      - enhancers.${item.enhancer}
      - enhance
    outs:
      - ${paths.data}/enhanced/${item.benchmark}/${item.enhancer}

  # Trackers without weights to train (OpenCV) and those `train_tracker` trains (their checkpoint is a
  # dependency): the same three runs each, without an enhancer, with each enhancer, and by day (`clean`).
  track_baseline:
    matrix:
      benchmark: ${pipeline.benchmarks}
      tracker: ${pipeline.untrained_trackers_in_use}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${item.tracker}
      enhancer=${pipeline.baseline_enhancer}
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${item.tracker}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${item.tracker}/${pipeline.baseline_enhancer}

  track_baseline_trained:
    matrix:
      benchmark: ${pipeline.benchmarks}
      tracker: ${pipeline.trained_trackers_in_use}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${item.tracker}
      enhancer=${pipeline.baseline_enhancer}
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.models}/${item.tracker}
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${item.tracker}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${item.tracker}/${pipeline.baseline_enhancer}

  # The reference row of every table: the frame-1 box held, once per benchmark (it reads no frames).
  track_reference:
    matrix:
      benchmark: ${pipeline.benchmarks}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${pipeline.reference_tracker}
      enhancer=none
    deps:
      - ${paths.prepared}/${item.benchmark}/index.json   # the boxes: it reads no frames
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${pipeline.reference_tracker}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${pipeline.reference_tracker}/none

  track:
    matrix:
      benchmark: ${pipeline.benchmarks}
      tracker: ${pipeline.untrained_trackers_in_use}
      enhancer: ${pipeline.enhancers}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${item.tracker}
      enhancer=${item.enhancer} track.label=${item.enhancer}
    deps:
      # the boxes; the frames it tracks are the enhanced ones (track.mode=online, or auto with a
      # deep tracker, enhances the prepared frames live: the enhanced folder, remade whenever
      # they change, still reruns it)
      - ${paths.prepared}/${item.benchmark}/index.json
      - ${paths.data}/enhanced/${item.benchmark}/${item.enhancer}
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${item.tracker}
      - enhancers.${item.enhancer}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${item.tracker}/${item.enhancer}

  track_trained:
    matrix:
      benchmark: ${pipeline.benchmarks}
      tracker: ${pipeline.trained_trackers_in_use}
      enhancer: ${pipeline.enhancers}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${item.tracker}
      enhancer=${item.enhancer} track.label=${item.enhancer}
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.data}/enhanced/${item.benchmark}/${item.enhancer}
      - ${paths.models}/${item.tracker}
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${item.tracker}
      - enhancers.${item.enhancer}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${item.tracker}/${item.enhancer}

  track_clean:
    matrix:
      benchmark: ${pipeline.clean_in_use}
      tracker: ${pipeline.untrained_trackers_in_use}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${item.tracker}
      enhancer=none track.frames=high
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${item.tracker}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${item.tracker}/clean

  track_clean_trained:
    matrix:
      benchmark: ${pipeline.clean_in_use}
      tracker: ${pipeline.trained_trackers_in_use}
    cmd: >-
      tae track --params params.yaml dataset=${item.benchmark} tracker=${item.tracker}
      enhancer=none track.frames=high
    deps:
      - ${paths.prepared}/${item.benchmark}
      - ${paths.models}/${item.tracker}
      - ${paths.code}/src/tae/trackers
    params:
      - trackers.${item.tracker}
      - track
    outs:
      - ${paths.results}/${item.benchmark}/${item.tracker}/clean

  evaluate:
    cmd: tae evaluate --params params.yaml
    deps:
      - ${paths.prepared}
      - ${paths.results}
      - ${paths.code}/src/tae/evaluation
      - ${paths.code}/src/tae/reporting/grid.py
    params:
      - evaluation
      - pipeline
    outs:
      - ${paths.metrics}/details
    metrics:
      - ${paths.metrics}/ope:
          cache: false
    plots:
      - ${paths.plots}:
          cache: false
          template: ope_curves
          x: threshold
          y: value

  report:
    cmd: tae report --params params.yaml
    deps:
      - ${paths.prepared}
      - ${paths.results}
      - ${paths.data}/enhanced
      - ${paths.metrics}/ope
      - ${paths.metrics}/train            # TAG, noise, IoU and fusion weights of the trained enhancers
      - ${paths.code}/src/tae/reporting
      - ${paths.code}/src/tae/evaluation
      - ${paths.code}/src/tae/environment.py   # the environment named in every report
    params:
      - evaluation
      - pipeline
      - report
    outs:
      - ${paths.reports}
