"""Write the composed config as a params.yaml (the root pipeline's or a paper pipeline's)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from omegaconf import OmegaConf

from tae.stages.config import compose

PIPELINE_OVERRIDES = "compose.yaml"


def composed_yaml(overrides: list[str]) -> str:
    """The YAML text ``dvc exp run`` would write for ``overrides`` (DVC dumps ``OmegaConf.to_yaml``)."""
    return OmegaConf.to_yaml(compose(overrides))


def pipeline_overrides(folder: str | Path) -> list[str]:
    """The Hydra overrides a paper pipeline folder is composed with (its ``compose.yaml``)."""
    path = Path(folder) / PIPELINE_OVERRIDES
    data = OmegaConf.load(path)
    return [str(o) for o in data.get("overrides", [])]


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="tae compose", description=__doc__)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. experiment=table3 dataset.root=/data")
    parser.add_argument("--out", default="params.yaml", help="file to write (default: params.yaml)")
    parser.add_argument("--pipeline", help="a pipelines/<name> folder: compose with its compose.yaml overrides "
                        "(plus any given here) into <folder>/params.yaml")
    parser.add_argument("--check", action="store_true", help="only check that the file is up to date (exit 1 if not)")
    parser.add_argument("--all", action="store_true", help="rewrite params.yaml and every pipelines/*/params.yaml")
    args = parser.parse_args(argv)
    if args.all:
        targets = [[]] + [["--pipeline", str(p.parent)] for p in sorted(Path("pipelines").glob(f"*/{PIPELINE_OVERRIDES}"))]
        return max(main(t + (["--check"] if args.check else [])) for t in targets)
    overrides = list(args.overrides)
    out = Path(args.out)
    if args.pipeline:
        overrides = pipeline_overrides(args.pipeline) + overrides
        out = Path(args.pipeline) / "params.yaml"
    text = composed_yaml(overrides)
    if args.check:
        current = out.read_text(encoding="utf-8") if out.is_file() else ""
        if current != text:
            print(f"{out} is out of date with conf/: run `tae compose{' --pipeline ' + args.pipeline if args.pipeline else ''}` "
                  "and commit it", file=sys.stderr)
            return 1
        return 0
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    print(f"wrote {out}")
    return 0
