"""``tae <command> [args]``: one console script; each command is a module of ``tae.stages``.

``tae train-enhancer ...`` runs ``tae.stages.train_enhancer.main(args)``. Adding a stage means
adding one module with a ``main(argv) -> int`` function and a one-line docstring. ``tae --help``
and ``tae <stage> --help`` read what they show from the stage's source (``ast``), so they import
no stage and none of the libraries a stage needs for its work.

Stages that compose ``conf/`` (``tae.stages.command.stage_main``) declare it with ``CONFIG_GROUPS``
(the groups their help lists, their own config node first) and ``EXAMPLES``, both literals. They
share the flags of ``tae.stages.command``: ``--help`` and Hydra's ``--cfg``, ``--info`` and
``--hydra-help``; ``-m`` sweeps run through ``hydra.main`` in ``stage_main``.
"""

from __future__ import annotations

import os
import pkgutil
import sys
from pathlib import Path

import tae.stages
from tae.stages.command import hang, read_stage_info, stage_flags, terminal_width

NOT_COMMANDS = ("command", "config")


def commands() -> dict[str, str]:
    """Available command names mapped to their module names."""
    return {
        info.name.replace("_", "-"): info.name
        for info in pkgutil.iter_modules(tae.stages.__path__)
        if not info.name.startswith("_") and info.name not in NOT_COMMANDS
    }


def stage_source(module: str) -> Path:
    """The source file of the stage module ``module`` (``tae.stages.<module>``)."""
    folder = Path(tae.stages.__path__[0])
    source = folder / f"{module}.py"
    return source if source.is_file() else folder / module / "__init__.py"


def _usage() -> str:
    lines = ["usage: tae <command> [args]", "", "commands:"]
    for command, module in sorted(commands().items()):
        lines += hang(f"  {command:<16} ", read_stage_info(stage_source(module)).summary, terminal_width())
    lines += ["", "Stage commands take Hydra overrides (e.g. `tae prepare dataset=synth`), `-m` for sweeps,",
              "`--cfg job` to print the composed config, or `--params params.yaml` to run from the",
              "DVC-composed parameters. `tae <command> --help` lists its config groups, keys and examples."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    available = commands()
    command, rest = (argv[0], argv[1:]) if argv else ("--help", [])
    try:
        if command in ("-h", "--help", "help"):
            print(_usage())
            return 0
        if command not in available:
            print(f"tae: unknown command {command!r}\n\n{_usage()}", file=sys.stderr)
            return 2
        info = read_stage_info(stage_source(available[command]))
        shown = stage_flags(info, rest, command) if info.config_groups else None  # no stage import
        if shown is not None:
            return shown
    except BrokenPipeError:  # `tae train --help | head`: the reader left; no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    import importlib

    from tae.errors import exit_status

    module = importlib.import_module(f"tae.stages.{available[command]}")
    return exit_status(command, lambda: module.main(rest))  # also for the commands without stage_main


if __name__ == "__main__":
    sys.exit(main())
