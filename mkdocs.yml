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
nav:
  - Home: index.md
  - Running the study: pipeline.md
  - Reproducing the paper: paper.md
  - Command line: cli.md
  - Data:
      - Benchmarks and readers: benchmarks.md
      - NightSynth: nightsynth.md
      - "stills: sequences from night photos": stills.md
  - Enhancement:
      - TAE and its training: tae.md
      - Enhancer zoo: enhancers.md
      - Training the baselines: baselines-training.md
  - Tracking and scoring:
      - Trackers: trackers.md
      - Training trackers: tracker-training.md
      - OPE scoring: ope.md
      - Tables, plots and DVC: reports.md
  - Project:
      - Layout: layout.md
      - Bad input and faults: reliability.md
      - Tests and development: development.md
  - API reference:
      - Boxes, errors, registries: api/boxes.md
      - Data: api/data.md
      - Models: api/models.md
      - Enhancers: api/enhancers.md
      - Trackers: api/trackers.md
      - Training: api/training.md
      - Evaluation: api/evaluation.md
      - Reporting: api/reporting.md
      - Stages: api/stages.md
