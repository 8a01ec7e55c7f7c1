"""Pipeline stages: each module has ``run(cfg)`` (the work) and ``main(argv)`` (the entry point)."""
