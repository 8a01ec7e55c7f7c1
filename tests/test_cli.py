"""The command line: `tae --help`, `tae <stage> --help`, Hydra's flags, and what start-up imports."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from tae import cli
from tae.stages import command as stage_command
from tae.stages.config import CONFIG_NAME, config_dir

REPO = Path(__file__).resolve().parents[1]
STAGE_MAIN_COMMANDS = ("enhance", "evaluate", "export", "prepare", "report", "track", "train", "train-enhancer")


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")]),
               TAE_CONFIG_DIR=str(REPO / "conf"), COLUMNS="100")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=300)


# Runs `tae.cli.main(argv)` in a fresh interpreter and reports what it imported.
PROBE = """
import json, sys
from tae.cli import main
status = main(json.loads(sys.argv[1]))
def watched(name):  # the heavy libraries and the stage modules (not config, command and their private helpers)
    parts = name.split(".")
    stage = parts[:2] == ["tae", "stages"] and len(parts) > 2 and parts[2] not in ("command", "config") and parts[2][0] != "_"
    return stage or parts[0] in ("torch", "lightning", "mlflow", "matplotlib")
loaded = sorted(m for m in sys.modules if watched(m))
print("\\n@@" + json.dumps({"status": status, "loaded": loaded}))
"""


def _tae(*argv: str) -> tuple[int, str, list[str]]:
    done = _python(PROBE, json.dumps(list(argv)))
    out, _, tail = done.stdout.rpartition("\n@@")
    assert tail, done.stderr
    report = json.loads(tail)
    return report["status"], out, report["loaded"]


def test_top_level_help_lists_every_command_without_importing_a_stage():
    status, out, loaded = _tae("--help")
    assert status == 0
    for command, module in cli.commands().items():
        summary = stage_command.read_stage_info(cli.stage_source(module)).summary
        assert summary and "\n".join(stage_command.hang(f"  {command:<16} ", summary, 100)) in out
    assert loaded == [], f"tae --help imported {loaded}"
    assert max(len(line) for line in out.splitlines()) <= 100  # wrapped to $COLUMNS


def test_stage_help_lists_groups_keys_examples_without_importing_the_stage():
    status, out, loaded = _tae("train", "--help")
    assert status == 0
    assert loaded == [], f"tae train --help imported {loaded}"
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("dataset:"))
    dataset = " ".join([lines[start], *(line for line in lines[start + 1 : start + 4] if line.startswith("     "))])  # wrapped
    assert "synth*" in dataset and "uavdark135" in dataset  # the options, the selected one starred
    assert any(line.strip().startswith("trainer:") and "ddp" in line for line in lines)
    key = next(line for line in lines if line.strip().startswith("train.data.hflip="))
    assert key.split()[0] == "train.data.hflip=0.5" and "probability" in key  # default and its comment
    assert "examples:" in lines and any(line.strip().startswith("tae train -m ") for line in lines)
    assert "-c, --cfg job|hydra|all" in out
    assert max(len(line) for line in lines if not line.startswith("  tae ")) <= 100  # examples stay whole


def test_stage_help_marks_the_selection_after_overrides():
    status, out, _ = _tae("track", "tracker=kcf", "enhancer=gamma", "--help")
    assert status == 0
    tracker = next(line for line in out.splitlines() if line.strip().startswith("tracker:"))
    assert "kcf*" in tracker and "csrt*" not in tracker
    assert "track.mode=auto" in out


@pytest.mark.parametrize("command", STAGE_MAIN_COMMANDS)
def test_each_stage_declares_existing_groups_and_composable_examples(command):
    from hydra import compose, initialize_config_dir

    info = stage_command.read_stage_info(cli.stage_source(cli.commands()[command]))
    available = stage_command.group_options(config_dir())
    assert info.config_groups and set(info.config_groups) <= set(available)
    assert info.examples
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        cfg = compose(CONFIG_NAME)
        assert info.config_groups[0] in cfg  # the stage's own node
        for example in info.examples:
            words = shlex.split(example, comments=True)
            assert words[:2] == ["tae", command], example
            args = words[2:]
            if any(a.startswith("-") for a in args):
                continue  # sweeps, params files and printing flags are not plain compositions
            compose(CONFIG_NAME, overrides=args)  # every example names real groups and keys


def test_cfg_job_prints_the_composed_config_and_a_package():
    status, out, loaded = _tae("train", "budget=tiny", "--cfg", "job")
    assert status == 0 and "torch" not in loaded and "tae.stages.train" not in loaded
    printed = yaml.safe_load(out)
    assert "hydra" not in printed and printed["train"]["run_name"] == "tae"
    status, out, _ = _tae("train", "--cfg", "job", "-p", "train.optim", "--resolve")
    assert status == 0 and out.startswith("# @package train.optim") and "lr:" in out
    status, out, _ = _tae("train", "--cfg", "hydra", "-p", "hydra.job.name")
    assert status == 0 and out.strip() == "train"


def test_info_and_version():
    status, out, _ = _tae("enhance", "--info", "defaults")
    assert status == 0 and "Defaults List" in out and "enhance/default" in out
    status, out, _ = _tae("prepare", "--version")
    assert status == 0 and out.startswith("Hydra ")


def test_cfg_job_with_params_prints_what_the_stage_reads(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(OmegaConf.to_yaml(OmegaConf.create(
        {"seed": 0, "enhancer": {"name": "none"}, "enhancers": {"tae": {"name": "tae", "weights": "m.ckpt"}}})))
    status, out, _ = _tae("enhance", "--params", str(params), "enhancer=tae", "seed=3", "--cfg", "job")
    assert status == 0
    printed = yaml.safe_load(out)
    assert printed["enhancer"] == {"name": "tae", "weights": "m.ckpt"} and printed["seed"] == 3


@pytest.mark.parametrize(("argv", "message"), [
    (("train", "--config-name", "other"), "--config-name is not supported"),
    (("train", "--resolve"), "--resolve and --package go with --cfg"),
    (("train", "-m", "seed=1,2", "--cfg", "job"), "-m runs a sweep"),
    (("train", "--bogus"), "unrecognized arguments: --bogus"),
    (("train", "nosuchgroup=x", "--cfg", "job"), "tae train: "),
])
def test_bad_flags_and_overrides_fail_with_one_message(argv, message):
    done = _python(PROBE, json.dumps(list(argv)))
    out, _, tail = done.stdout.rpartition("\n@@")
    assert json.loads(tail)["status"] == 2
    assert message in done.stderr and "Traceback" not in done.stderr


def test_stage_modules_import_no_library_their_start_up_does_not_need():
    # Imported in this order each check sees only what that stage added.
    code = """
import importlib, json, sys
allowed = json.loads(sys.argv[1])
heavy = ("torch", "lightning", "mlflow", "matplotlib")
bad = {}
for module, ok in allowed:
    importlib.import_module("tae.stages." + module)
    extra = [m for m in heavy if m in sys.modules and m not in ok]
    if extra:
        bad[module] = extra
print(json.dumps(bad))
"""
    order = [(m, []) for m in ("prepare", "evaluate", "report", "train", "train_enhancer", "export", "enhance", "track")]
    done = _python(code, json.dumps(order))
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == {}


def test_a_command_without_stage_main_reports_a_config_error_in_one_line(tmp_path):
    # `tae compose` parses its own arguments; a bad override still ends in one line, not Hydra's traceback.
    done = _python("import sys; from tae.cli import main; sys.exit(main(sys.argv[1:]))",
                   "compose", "--out", str(tmp_path / "params.yaml"), "+dataset@datasets.darksot=darksot")
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("tae compose: ") and "appears more than once" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "params.yaml").exists()


def test_building_an_opencv_tracker_imports_no_deep_tracker_module():
    # Every track cell and each of its workers builds its tracker: the OpenCV ones must not pay
    # for torch and the deep-tracker modules.
    code = """
import json, sys
from tae.trackers import make_tracker
make_tracker("kcf")
print(json.dumps(sorted(m for m in sys.modules if m == "torch" or m.startswith(("tae.trackers.", "torch.")))))
"""
    done = _python(code)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout)
    assert "torch" not in loaded and "tae.trackers.opencv" in loaded, loaded


def test_read_stage_info_reads_literals_and_names_a_bad_one(tmp_path):
    source = tmp_path / "stage.py"
    source.write_text('"""Do a thing.\n\nMore."""\nCONFIG_GROUPS = ("a", "b")\nEXAMPLES = ("tae x k=1",)\n')
    info = stage_command.read_stage_info(source)
    assert info.summary == "Do a thing." and info.config_groups == ("a", "b") and info.examples == ("tae x k=1",)
    source.write_text("CONFIG_GROUPS = tuple(GROUPS)\n")
    with pytest.raises(ValueError, match=r"stage\.py:1: CONFIG_GROUPS must be a literal"):
        stage_command.read_stage_info(source)


def test_key_comments_and_leaves(tmp_path):
    path = tmp_path / "node.yaml"
    path.write_text(
        "# header\n"
        "a: 1            # the a,\n"
        "                # continued\n"
        "  # not a continuation\n"
        "b: '#not a comment'\n"
        "c:\n"
        "  d: x          # nested d\n"
        "  e: [1, 2]\n"
        "f:              # a mapping shown as one entry\n"
        "  g: 1\n"
    )
    comments = stage_command.key_comments(path)
    assert comments == {"a": "the a, continued", "c.d": "nested d", "f": "a mapping shown as one entry"}
    node = OmegaConf.to_container(OmegaConf.load(path))
    assert list(stage_command.leaves(node, comments)) == [("a", 1), ("b", "#not a comment"), ("c.d", "x"), ("c.e", [1, 2]),
                                                ("f", {"g": 1})]
