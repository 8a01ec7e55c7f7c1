"""The how-to pages, followed step by step in a copy of the repository, so a recipe cannot rot.

Each page of ``docs/how-to/`` is read top to bottom and its fenced blocks are applied in order:

* a block with ``title="<path>"`` (other than ``bash``) is a file of the recipe: written to that
  path, or, for a ``diff`` block, its ``+`` lines inserted after the unchanged lines it shows;
* an untitled ``bash`` block runs in the copy as written, except that ``/data/<Name>`` is a small
  tree this test builds in that benchmark's layout, and ``dvc repro`` runs as ``dvc status``: the
  study itself takes minutes (``test_pipeline_run`` runs it on the tiny budget), what a recipe's
  last step must show is that the study's DAG now holds the new cells, each to be run;
* a titled ``bash`` block (the paper's tables on a GPU machine with the authors' checkpoints) is
  shown, not run.

A page that needs more than a copy of the repository (a SLURM cluster, a browser) is followed by
a test module of its own that names it (``how-to/<page>``), with ``blocks`` and ``follow`` from here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO_ROOT
from tae.data import write_frame
from test_pipeline_run import copy_repository

HOWTO = REPO_ROOT / "docs" / "how-to"
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```\s*$", re.S | re.M)
TITLE = re.compile(r'title="([^"]+)"')
TESTED = {"add-enhancer.md", "add-tracker.md", "add-benchmark.md", "real-data.md"}


def blocks(page: Path) -> list[tuple[str, str | None, str]]:
    """``(language, title or None, body)`` of every fenced block of ``page``, in order."""
    out = []
    for lang, info, body in FENCE.findall(page.read_text(encoding="utf-8")):
        title = TITLE.search(info)
        out.append((lang, title.group(1) if title else None, body))
    return out


def apply_diff(path: Path, body: str) -> None:
    """Insert the diff's ``+`` lines after the unchanged (`` ``-prefixed) lines they follow."""
    lines = path.read_text(encoding="utf-8").splitlines()
    context = [ln[1:] for ln in body.splitlines() if ln.startswith(" ")]
    added = [ln[1:] for ln in body.splitlines() if ln.startswith("+")]
    assert context and added, f"{path.name}: a diff block needs unchanged lines and + lines"
    for i in range(len(lines) - len(context) + 1):
        if lines[i:i + len(context)] == context:
            lines[i + len(context):i + len(context)] = added
            path.write_text("\n".join(lines) + "\n", encoding="utf-8")
            return
    raise AssertionError(f"{path}: the diff's unchanged lines {context} are not in the file")


def moving_square(folder: Path, n_frames: int, digits: int, seed: int) -> np.ndarray:
    """``n_frames`` JPEG frames of a bright square moving over dark texture; returns the boxes."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    background = rng.integers(0, 60, (72, 96, 3)).astype(np.uint8)
    target = rng.integers(140, 256, (16, 18, 3)).astype(np.uint8)
    boxes = []
    for i in range(n_frames):
        x, y = 30 + i, 24 + i // 2
        frame = background.copy()
        frame[y:y + 16, x:x + 18] = target
        write_frame(folder / f"{i + 1:0{digits}d}.jpg", frame)
        boxes.append([x, y, 18, 16])
    return np.array(boxes, dtype=float)


def write_boxes(path: Path, boxes: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(",".join(f"{v:g}" for v in row) + "\n" for row in boxes))


def build_data(data: Path) -> None:
    """The trees the how-to pages name: UAVDark135, DarkSOT and HarbourNight, two sequences each."""
    for k, seq in enumerate(("car1", "person2")):
        boxes = moving_square(data / "UAVDark135" / "Sequences" / seq, 12, 5, k)
        write_boxes(data / "UAVDark135" / "anno_revise" / f"{seq}.txt", boxes)
    darksot = data / "DarkSOT"
    for k, seq in enumerate(("Car_001", "People_002")):
        write_boxes(darksot / seq / "groundtruth_rect.txt", moving_square(darksot / seq / "img", 12, 4, 10 + k))
    (darksot / "classes.txt").write_text("Car_001,Car\nPeople_002,People\n")
    (darksot / "train.txt").write_text("Car_001\n")
    (darksot / "test.txt").write_text("People_002\n")
    harbour = data / "HarbourNight"
    for k, seq in enumerate(("boat_1", "person_2")):
        clip = harbour / "clips" / seq
        write_boxes(clip / "groundtruth.txt", moving_square(clip / "frames", 12, 4, 20 + k))
    (harbour / "test.txt").write_text("boat_1\nperson_2\n")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> tuple[Path, dict[str, str], Path]:
    repo = copy_repository(tmp_path_factory.mktemp("howto") / "repo")
    data = tmp_path_factory.mktemp("data")
    build_data(data)
    env = {k: v for k, v in os.environ.items() if k not in ("MLFLOW_TRACKING_URI", "TAE_PARENT_RUN_ID", "DVC_ROOT")}
    env.update(PATH=f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}",
               PYTHONPATH=str(repo / "src"), DVC_NO_ANALYTICS="1", OMP_NUM_THREADS="1")
    return repo, env, data


def follow(page: str, workspace) -> str:
    """Apply every block of ``docs/how-to/<page>`` in the copy; returns what the commands printed."""
    repo, env, data = workspace
    printed = []
    for lang, title, body in blocks(HOWTO / page):
        if lang == "bash" and title is None:
            script = re.sub(r"/data/(?=[A-Z])", f"{data}/", body)
            script = re.sub(r"^dvc repro$", "dvc status", script, flags=re.M)
            run = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=repo, env=env,
                                 capture_output=True, text=True, timeout=900)
            assert run.returncode == 0, f"{page}: this block failed ({run.returncode}):\n{body}\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
            printed.append(run.stdout + run.stderr)
        elif title is not None and lang != "bash":
            target = repo / title
            if lang == "diff":
                apply_diff(target, body)
            else:
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(body, encoding="utf-8")
    return "\n".join(printed)


def test_every_howto_page_is_followed_by_a_test() -> None:
    pages = {p.name for p in HOWTO.glob("*.md")}
    assert TESTED <= pages, f"tested pages missing from docs/how-to: {TESTED - pages}"
    runnable = {p for p in pages if any(lang == "bash" and t is None for lang, t, _ in blocks(HOWTO / p))}
    # a page that needs more than this copy (a SLURM cluster, a browser) is followed by a test of its own
    elsewhere = {p for p in runnable - TESTED
                 if any(f"how-to/{p}" in f.read_text(encoding="utf-8") for f in Path(__file__).parent.glob("test_*.py")
                        if f.name != Path(__file__).name)}
    assert runnable <= TESTED | elsewhere, f"how-to pages with commands that no test follows: {sorted(runnable - TESTED - elsewhere)}"


def test_add_an_enhancer(workspace) -> None:
    printed = follow("add-enhancer.md", workspace)
    repo = workspace[0]
    assert len(list((repo / "results/synth/kcf/log_curve").glob("*_time.txt"))) == 2
    assert (repo / "metrics/log_curve_kcf.json").is_file()
    assert "track@synth-kcf-log_curve:" in printed and "enhance@synth-log_curve:" in printed


def test_add_a_tracker(workspace) -> None:
    printed = follow("add-tracker.md", workspace)
    repo = workspace[0]
    boxes = np.loadtxt(next((repo / "results/synth/ncc/gamma").glob("*[0-9].txt")), delimiter=",")
    assert boxes.shape[1] == 4 and np.isfinite(boxes).all()
    assert (repo / "metrics/ncc_gamma.json").is_file()
    assert "track@synth-ncc-tae:" in printed and "track_baseline@synth-ncc:" in printed


def test_add_a_benchmark(workspace) -> None:
    printed = follow("add-benchmark.md", workspace)
    repo = workspace[0]
    report = (repo / "data/prepared/harbour/report.md").read_text()
    assert "boat_1" in report and "person_2" in report
    assert (repo / "metrics/harbour_kcf_gamma.json").is_file()
    assert "prepare@harbour:" in printed and "track@harbour-csrt-tae:" in printed


def test_run_the_study_on_real_data(workspace) -> None:
    printed = follow("real-data.md", workspace)
    repo = workspace[0]
    assert (repo / "metrics/uavdark135_kcf_clahe.json").is_file()
    assert "People_002" in (repo / "data/prepared/darksot/report.md").read_text()
    assert "prepare@uavdark135:" in printed and "track@uavdark135-mosse-tae:" in printed

