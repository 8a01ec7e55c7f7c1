# Hydra overrides this paper pipeline is composed with: `tae compose --pipeline pipelines/table3` writes params.yaml.
# Add real-data overrides on the command line (docs/how-to/real-data.md gives one command per table).
overrides:
  - experiment=table3
  - paths.code=../..
