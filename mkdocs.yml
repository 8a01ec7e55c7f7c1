site_name: tae
site_description: Target-Aware Enhancer for night-time UAV tracking, as a reproducible pipeline
repo_name: tae
docs_dir: docs
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  font: false          # the system's fonts: the site loads nothing from the web (KaTeX is in docs/assets/katex/)
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_submodules: true
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true
extra_javascript:
  - assets/katex/katex.min.js
  - assets/math.js
extra_css:
  - assets/katex/katex.min.css
nav:
  - Home: index.md
  - Tutorial:
      - "Your first study, from set-up to MLflow": tutorial/first-study.md
  - How-to guides:
      - Run the study on real data: how-to/real-data.md
      - Add an enhancer: how-to/add-enhancer.md
      - Add a tracker: how-to/add-tracker.md
      - Add a benchmark: how-to/add-benchmark.md
      - Compare runs in MLflow: how-to/mlflow.md
      - Run the study on a cluster: how-to/cluster.md
  - Reference:
      - Command line: reference/cli.md
      - "Running the study: keys, views, sweeps": reference/pipeline.md
      - The paper pipelines: reference/paper-pipelines.md
      - Benchmarks and readers: reference/benchmarks.md
      - NightSynth: reference/nightsynth.md
      - "stills: sequences from night photos": reference/stills.md
      - TAE: reference/tae.md
      - Training TAE: reference/tae-training.md
      - Enhancer zoo: reference/enhancers.md
      - Enhancer methods: reference/enhancer-methods.md
      - Training the baselines: reference/baselines-training.md
      - Inference runtimes and threads: reference/runtimes.md
      - Trackers and tae track: reference/trackers.md
      - "Deep trackers: pysot family": reference/deep-trackers.md
      - "Deep trackers: OSTrack family": reference/ostrack-family.md
      - Training trackers: reference/tracker-training.md
      - OPE scoring: reference/ope.md
      - Tables, plots and DVC: reference/reports.md
      - Bad input and faults: reference/reliability.md
      - Checked where it enters: reference/input-checks.md
      - Project layout: reference/layout.md
      - Tests and development: reference/development.md
      - API:
          - Boxes, errors, registries: api/boxes.md
          - Data: api/data.md
          - Models: api/models.md
          - Enhancers: api/enhancers.md
          - Trackers: api/trackers.md
          - Training: api/training.md
          - Evaluation: api/evaluation.md
          - Reporting: api/reporting.md
          - Stages: api/stages.md
  - Explanation:
      - "TAE's design: Eq. 4 and 8, the bound, α": explanation/tae-design.md
      - NightSynth's night model: explanation/nightsynth-model.md
      - Calibration against real night: explanation/calibration.md
      - How OPE is exact and fast: explanation/ope-exactness.md
      - Why the thread rule: explanation/threads.md
      - Disk and DVC's cache: explanation/dvc-cache.md
  - Measurements:
      - "TAE: ablation and candidates": measurements/tae-ablation.md
      - "TAE in front of the trackers": measurements/tae-tracking.md
      - "TAE: speed": measurements/tae-speed.md
      - NightSynth against real night: measurements/night-calibration.md
      - Parity with the official code: measurements/parity.md
      - Enhancer speed: measurements/enhancer-speed.md
      - Tracker speed: measurements/tracker-speed.md
      - "LPAT trained by day: night, enhancers, budget": measurements/tracker-training.md
      - Speed of the tooling: measurements/tooling-speed.md
