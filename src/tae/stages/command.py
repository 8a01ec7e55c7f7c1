"""The command line of a stage: ``stage_main`` runs it; ``--help`` and Hydra's flags print instead.

Three ways to run a stage, one ``run(cfg)`` behind them:

* ``tae <stage> key=value group=option ...``: composes ``conf/`` with the Hydra compose API;
* ``tae <stage> -m key=a,b ...``: a Hydra multirun through ``hydra.main`` (launchers, sweeps);
* ``tae <stage> --params params.yaml [key=value ...]``: reads the DVC-composed ``params.yaml``
  (what ``dvc.yaml`` stages use, so ``dvc exp run -S`` takes effect).

``tae <stage> --help`` (the stage's config groups and options, its own keys with their defaults,
examples) and Hydra's ``--cfg job|hydra|all`` (``-p``, ``--resolve``), ``--info`` and
``--hydra-help``, implemented on Hydra's compose API. What a help shows of a stage is read from the
stage module's source (``ast``): its docstring and the literals ``CONFIG_GROUPS`` and ``EXAMPLES``,
so a help imports no stage: ``tae.cli`` calls ``stage_flags`` before it imports one, and
``stage_main`` calls it for a stage run as a module.
"""

from __future__ import annotations

import ast
import re
import shutil
import sys
import textwrap
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tae.errors import exit_status

if TYPE_CHECKING:
    from omegaconf import DictConfig

# What `stage_main` does itself; any other flag is one of the flags below.
RUN_FLAGS = ("--params", "-m", "--multirun")
# Hydra flags that need `hydra.main` (a config search path of its own, or a job runner).
UNSUPPORTED_FLAGS = {
    "config_path": "--config-path", "config_name": "--config-name", "config_dir": "--config-dir",
    "shell_completion": "--shell-completion", "experimental_rerun": "--experimental-rerun", "run": "--run",
}
VALUE_WIDTH = 34  # a default longer than this is cut with "…" in a stage's help
SETTING_WIDTH = VALUE_WIDTH + 14


def terminal_width() -> int:
    """Columns the help wraps to: the terminal's (``$COLUMNS``), 100 when not a terminal."""
    return max(60, shutil.get_terminal_size((100, 24)).columns)


def hang(prefix: str, text: str, width: int) -> list[str]:
    """``prefix`` + ``text`` wrapped to ``width``, continuation lines indented under ``text``."""
    if not text:
        return [prefix.rstrip()]
    wrapped = textwrap.wrap(text, max(20, width - len(prefix)), break_long_words=False, break_on_hyphens=False)
    return [prefix + wrapped[0], *[" " * len(prefix) + line for line in wrapped[1:]]]


@dataclass(frozen=True)
class StageInfo:
    """What a stage module's help shows, read from its source without importing it."""

    doc: str
    config_groups: tuple[str, ...] = ()  # empty: the stage does not compose conf/ (or lists every group)
    examples: tuple[str, ...] = ()

    @property
    def summary(self) -> str:
        """The docstring's first line."""
        return self.doc.splitlines()[0] if self.doc else ""


def read_stage_info(source: str | Path) -> StageInfo:
    """The docstring and the literal ``CONFIG_GROUPS`` / ``EXAMPLES`` of a module's source file."""
    tree = ast.parse(Path(source).read_text(encoding="utf-8"), str(source))
    values: dict[str, tuple[str, ...]] = {}
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Name) and target.id in ("CONFIG_GROUPS", "EXAMPLES"):
                    try:
                        values[target.id] = tuple(str(v) for v in ast.literal_eval(node.value))
                    except (TypeError, ValueError):
                        raise ValueError(f"{source}:{node.lineno}: {target.id} must be a literal tuple of strings") from None
    return StageInfo((ast.get_docstring(tree) or "").strip(), values.get("CONFIG_GROUPS", ()), values.get("EXAMPLES", ()))


def stage_info_of(run: Any) -> StageInfo:
    """The ``StageInfo`` of the module that defines the stage function ``run``."""
    source = getattr(sys.modules.get(getattr(run, "__module__", "")), "__file__", None)
    return read_stage_info(source) if source and source.endswith(".py") else StageInfo("")


# ---- running a stage ---------------------------------------------------------------------------


def stage_main(run: Callable[[DictConfig], Any], argv: list[str], prog: str) -> int:
    """Parse a stage's arguments, build its config one of the three ways, and call ``run``; errors
    a user can act on (and Ctrl-C) end in one line (``tae.errors.exit_status``)."""
    return exit_status(prog, lambda: _stage_main(run, argv, prog))


def _stage_main(run: Callable[[DictConfig], Any], argv: list[str], prog: str) -> int:
    from omegaconf import OmegaConf

    from tae.errors import hydra_raises
    from tae.stages._checks import check_ranges, hydra_errors
    from tae.stages.config import CONFIG_NAME, compose, config_dir, load_params

    shown = stage_flags(stage_info_of(run), argv, prog)  # --help, --cfg, --info: print instead of running
    if shown is not None:
        return shown
    if "--params" in argv:
        i = argv.index("--params")
        if i + 1 >= len(argv):
            print(f"tae {prog}: --params needs a file", file=sys.stderr)
            return 2
        rest = argv[:i] + argv[i + 2 :]
        run(load_params(argv[i + 1], rest))
        return 0
    if "-m" in argv or "--multirun" in argv:
        import hydra

        from tae.stages._resolvers import register

        register()

        def job(cfg: DictConfig) -> None:
            OmegaConf.resolve(cfg)
            check_ranges(cfg)
            run(cfg)

        saved = sys.argv
        sys.argv = [f"tae {prog}"] + argv + [f"hydra.job.name={prog}"]
        conf = config_dir()
        try:  # the sweep's errors, Hydra's own included, reach exit_status and end in one line
            with hydra_raises(), hydra_errors(argv, conf, lambda: compose([], conf)):
                hydra.main(config_path=str(conf), config_name=CONFIG_NAME, version_base="1.3")(job)()
        finally:
            sys.argv = saved
        return 0
    run(compose(argv))
    return 0


# ---- flags of the stages that compose conf/ -------------------------------------------------


def stage_flags(info: StageInfo, argv: list[str], prog: str) -> int | None:
    """Handle ``--help``, ``--cfg``, ``--info``, ``--hydra-help``, ``--version``: print and return the
    exit status. ``None`` means ``argv`` asks to run the stage (``stage_main`` goes on)."""
    if all(not a.startswith("-") or a in RUN_FLAGS for a in argv):
        return None
    from hydra._internal.utils import get_args_parser  # Hydra's own parser: flags parse as under hydra.main
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    parser = get_args_parser()
    parser.prog = f"tae {prog}"
    parser.add_argument("--params", help="run from a DVC-composed params.yaml instead of composing conf/")
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse has printed the error (2) or the version (0)
        return int(exit_.code or 0)
    unsupported = [flag for dest, flag in UNSUPPORTED_FLAGS.items() if getattr(args, dest)]
    if unsupported:
        print(f"tae {prog}: {', '.join(unsupported)} is not supported: stages compose conf/ "
              "(set TAE_CONFIG_DIR to use another config folder); running is the default", file=sys.stderr)
        return 2
    overrides = list(args.overrides)
    try:
        return _print_flag(info, prog, parser, args, overrides)
    except (HydraException, OmegaConfBaseException) as err:  # a bad override: one line, no traceback
        print(f"tae {prog}: {err}", file=sys.stderr)
        return 2


def _print_flag(info: StageInfo, prog: str, parser: Any, args: Any, overrides: list[str]) -> int | None:
    if args.help:
        print(stage_help(info, prog, overrides, args.params))
        return 0
    if args.multirun:
        if args.cfg or args.info or args.hydra_help or args.resolve or args.package:
            print(f"tae {prog}: -m runs a sweep; --cfg and --info print one composition (drop -m and give "
                  "one value per key)", file=sys.stderr)
            return 2
        return None  # the sweep: `stage_main` hands it to hydra.main
    if (args.resolve or args.package) and not args.cfg:
        print(f"tae {prog}: --resolve and --package go with --cfg", file=sys.stderr)
        return 2
    if args.params and (args.info or args.hydra_help):
        print(f"tae {prog}: --info and --hydra-help describe the composition of conf/; with --params "
              "there is none (`--params FILE --cfg job` prints what the stage reads)", file=sys.stderr)
        return 2
    if args.cfg and args.params:
        return _show_params(args.params, overrides, args.cfg, args.package, prog)
    try:
        with _hydra(prog) as hydra:
            from tae.stages.config import CONFIG_NAME

            if args.cfg:
                hydra.show_cfg(CONFIG_NAME, overrides, args.cfg, args.package, resolve=args.resolve)
            elif args.info:
                hydra.show_info(args.info, CONFIG_NAME, overrides)
            elif args.hydra_help:
                hydra.hydra_help(CONFIG_NAME, parser, args)
            else:
                return None
    except SystemExit as exit_:  # show_cfg exits 1 naming a package it cannot find
        return int(exit_.code or 0)
    return 0


def _show_params(path: str, overrides: list[str], cfg_type: str, package: str | None, prog: str) -> int:
    from omegaconf import Container, OmegaConf

    from tae.stages.config import load_params

    if cfg_type != "job":
        print(f"tae {prog}: a params.yaml has no hydra node; use --cfg job", file=sys.stderr)
        return 2
    cfg = load_params(path, overrides)
    node = OmegaConf.select(cfg, package) if package and package != "_global_" else cfg
    if node is None:
        print(f"package '{package}' not found in config", file=sys.stderr)
        return 1
    if isinstance(node, Container):
        print(f"# @package {package}" if package else f"# {path}, as `tae {prog} --params` reads it")
        sys.stdout.write(OmegaConf.to_yaml(node))
    else:
        print(node)
    return 0


@contextmanager
def _hydra(prog: str) -> Iterator[Any]:
    """Hydra's ``Hydra`` object over ``conf/`` (what ``hydra.main`` drives), from the compose API."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from tae.stages.config import config_dir

    with initialize_config_dir(str(config_dir()), version_base="1.3", job_name=prog):
        yield GlobalHydra.instance().hydra


# ---- `tae <stage> --help` ---------------------------------------------------------------------


def group_options(conf: Path) -> dict[str, list[str]]:
    """Every config group of ``conf`` (folders of ``.yaml`` files, nested ones as ``a/b``) and its options."""
    groups = {}
    for folder in sorted(p for p in conf.rglob("*") if p.is_dir()):
        options = sorted(p.stem for p in folder.glob("*.yaml"))
        if options:
            groups[folder.relative_to(conf).as_posix()] = options
    return groups


_KEY_LINE = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][\w-]*):(?P<rest>.*)$")


def key_comments(path: Path) -> dict[str, str]:
    """Dotted key → its trailing ``# comment`` in a block-style YAML file (``a.b`` for nested keys);
    comment-only lines whose ``#`` lines up with it continue it."""
    comments: dict[str, str] = {}
    stack: list[tuple[int, str]] = []
    last: tuple[str, int] | None = None  # the key whose comment may continue, and its "#" column
    for line in path.read_text(encoding="utf-8").splitlines():
        match = _KEY_LINE.match(line)
        if not match:
            stripped = line.lstrip()
            if last and stripped.startswith("#") and len(line) - len(stripped) == last[1]:
                comments[last[0]] += " " + stripped[1:].strip()
            else:
                last = None
            continue
        indent, key = len(match["indent"]), match["key"]
        while stack and stack[-1][0] >= indent:
            stack.pop()
        dotted = ".".join([k for _, k in stack] + [key])
        at = _comment_start(match["rest"])
        last = None
        if at is not None and match["rest"][at + 1 :].strip():
            comments[dotted] = match["rest"][at + 1 :].strip()
            last = (dotted, len(line) - len(match["rest"]) + at)
        stack.append((indent, key))
    return comments


def _comment_start(text: str) -> int | None:
    """Where the ``#`` of a trailing comment is in ``text`` (outside quotes), if there is one."""
    quote = None
    for i, char in enumerate(text):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (i == 0 or text[i - 1].isspace()):
            return i
    return None


def leaves(node: Any, comments: dict[str, str], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``(dotted key, value)`` of the keys a help lists: every leaf of a plain nested dict, except that
    a dict whose own key carries a comment is one entry (lists and empty dicts are leaves)."""
    for key, value in node.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value and name not in comments:
            yield from leaves(value, comments, f"{name}.")
        else:
            yield name, value


def _show(value: Any) -> str:
    text = _flow(value)
    return text if len(text) <= VALUE_WIDTH else text[: VALUE_WIDTH - 1] + "…"


def _flow(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return " ".join(str(value).split()) or '""'


def stage_help(info: StageInfo, prog: str, overrides: list[str], params: str | None = None) -> str:
    """``tae <prog> --help``: usage, what the stage does, its config groups with their options (the
    selected one starred), its own keys with their defaults and comments, examples and flags."""
    from hydra import compose
    from omegaconf import OmegaConf

    from tae.stages.config import CONFIG_NAME, config_dir

    conf = config_dir()
    available = group_options(conf)
    groups = [g for g in info.config_groups if g in available] or list(available)
    with _hydra(prog):
        cfg = compose(CONFIG_NAME, overrides=overrides, return_hydra_config=True)
    choices = dict(cfg.hydra.runtime.choices)
    lines = [f"usage: tae {prog} [key=value | group=option ...] [-m] [--params params.yaml]",
             f"       tae {prog} --cfg job|hydra|all [-p KEY] [--resolve] | --info [WHAT] | --help", ""]
    width, column = terminal_width(), max(len(g) for g in groups) + 1
    for line in info.doc.splitlines():  # long lines wrapped, the docstring's own breaks and indents kept
        stripped = line.lstrip()
        lines += hang(line[: len(line) - len(stripped)], stripped, width) if stripped else [""]
    lines += [""] if info.doc else []
    after = f" after {' '.join(overrides)}" if overrides else ""
    lines += hang("", f"config groups (group=option; * marks the selection{after}):", width)
    for group in groups:
        chosen = choices.get(group)
        options = [f"{o}*" if o == chosen else o for o in available[group]]
        listed = ", ".join(options) + ("" if chosen else "   (none selected)")
        lines += hang(f"  {group + ':':<{column}} ", listed, width)
    own = info.config_groups[0] if info.config_groups and info.config_groups[0] in cfg else None
    if own:
        source = conf / own / f"{choices.get(own)}.yaml"
        comments = key_comments(source) if source.is_file() else {}
        origin = source.relative_to(conf.parent) if source.is_file() else conf.name
        lines += ["", *hang("", f"{own} keys (defaults as composed from {origin} and the groups above; "
                                "${...} resolves at run time):", width)]
        node = OmegaConf.to_container(cfg[own], resolve=False)
        for key, value in leaves(node, comments):
            setting = f"{own}.{key}={_show(value)}"
            lines += hang(f"  {setting:<{SETTING_WIDTH}} ", comments.get(key, ""), width)
    if info.examples:
        lines += ["", "examples:", *[f"  {e}" for e in info.examples]]
    launchers = ", ".join(available.get("launcher", []))
    flags = {
        "--params FILE": "run from a DVC-composed params.yaml (what `dvc repro` does); overrides apply",
        "-m, --multirun": f"sweep comma-separated values through Hydra (launcher={launchers})",
        "-c, --cfg job|hydra|all": "print the composed config instead of running (-p KEY: one node; --resolve)",
        "-i, --info [WHAT]": "Hydra's composition info: all, config, defaults, defaults-tree, plugins, searchpath",
        "--hydra-help, --version": "Hydra's own help and version",
    }
    lines += ["", "flags:"]
    for flag, text in flags.items():
        lines += hang(f"  {flag:<24} ", text, width)
    if params:
        lines += ["", f"(--params {params}: the run reads that file; `--params {params} --cfg job` prints it)"]
    return "\n".join(lines)
