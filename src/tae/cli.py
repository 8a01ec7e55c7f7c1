"""``tae <command> [args]``: one console script; each command is a module of ``tae.stages``.

``tae train-enhancer ...`` runs ``tae.stages.train_enhancer.main(args)``. Adding a stage means
adding one module with a ``main(argv) -> int`` function and a one-line docstring.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys

import tae.stages


def commands() -> dict[str, str]:
    """Available command names mapped to their module names."""
    return {
        info.name.replace("_", "-"): info.name
        for info in pkgutil.iter_modules(tae.stages.__path__)
        if not info.name.startswith("_") and info.name not in ("config",)
    }


def _usage() -> str:
    lines = ["usage: tae <command> [args]", "", "commands:"]
    for command, module in sorted(commands().items()):
        doc = (importlib.import_module(f"tae.stages.{module}").__doc__ or "").strip().splitlines()
        lines.append(f"  {command:<16} {doc[0] if doc else ''}")
    lines += ["", "Stage commands take Hydra overrides (e.g. `tae prepare dataset=synth`), `-m` for sweeps,",
              "or `--params params.yaml` to run from the DVC-composed parameters."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    available = commands()
    command, rest = argv[0], argv[1:]
    if command not in available:
        print(f"tae: unknown command {command!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(f"tae.stages.{available[command]}")
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
