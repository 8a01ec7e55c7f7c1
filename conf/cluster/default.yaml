# `tae cluster`: the stale cells of a DVC pipeline as parallel jobs through submitit (SLURM, or
# processes on this machine), each recorded with `dvc commit` when it ends well. These defaults
# suit a GPU cluster; `cluster=cpu` for CPU-only nodes, `cluster=local` for one machine.
executor: slurm          # slurm (sbatch) | local (processes on this machine)
pipeline: .              # the folder of the dvc.yaml to run: . or pipelines/<table>
targets: []              # stages or cells to run, with their upstream ([]: the whole pipeline)
jobs: 0                  # cells running at once (0: no cap on SLURM, one per CPU for local)
submit_jobs: 1           # cells of `where: submit` kinds running at once on this machine (slurm)
folder: .cluster/%j      # submitit's job files and logs, in the pipeline folder (shared storage)
poll_s: 2.0              # seconds between reads of the job states
check_shared: true       # each job first checks that it sees the pipeline folder (a token file)
setup: []                # shell lines run before each SLURM job, e.g. ["source /shared/tae/.venv/bin/activate"]
mlflow:
  server: auto           # auto: an MLflow server on this machine for executor=slurm with the SQLite store | true | false
  host: 127.0.0.1        # where the cells reach it (several nodes: this node's address on the cluster network)
  port: 0                # 0: a free port
# Per stage kind: the first kind whose `match` globs take the stage's name (train, train_enhancer
# and train_tracker are all `train*`); a stage no kind matches gets `default`, and every kind's
# unset keys are `default`'s. where: cluster (a job of the executor) | submit (this machine).
# slurm: further sbatch options, e.g. {account: lab, qos: normal, constraint: a100}.
resources:
  train:
    match: [train*]
    gpus: 1
    cpus: 8
    mem_gb: 32
    time_min: 720
  enhance:
    match: [enhance*]
    gpus: 1
    cpus: 4
    mem_gb: 16
    time_min: 120
  track:
    match: [track*]
    gpus: 1              # deep trackers and online enhancement
    cpus: 4
    mem_gb: 16
    time_min: 240
  prepare:
    match: [prepare*]
    gpus: 0
    cpus: 4
    mem_gb: 16
    time_min: 120
  report:
    match: [evaluate*, report*]
    where: submit        # scoring and tables read every result and take seconds
  default:
    where: cluster
    gpus: 0
    cpus: 2
    mem_gb: 8
    time_min: 120
    partition: null
    slurm: {}
