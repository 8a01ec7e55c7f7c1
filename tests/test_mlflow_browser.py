"""MLflow's UI in a real browser, as docs/how-to/mlflow.md tells a person to use it: after `dvc repro`
of `pipelines/table3` (tiny budget), the address `tae evaluate` prints (the one the page gives)
shows Table 3's rows with their AUC, best first, and the page's three clicks from `mlflow ui`
reach the same table once the browser is on MLflow's model-training pages. The address and the
clicks are read from the page, so it cannot drift from what is tested.

Headless Chromium (Debian's `chromium`) over the DevTools protocol, `mlflow server` on 127.0.0.1.
`tools/browser_test.sh` installs Chromium and runs this file.
"""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path

import pytest

from test_pipeline_run import _env, _run, copy_repository

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from mlflow_browser import chromium, experiment_id, find_chromium, mlflow_ui  # noqa: E402

from tae.tracking import UI_ADDRESS  # noqa: E402

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(find_chromium() is None, reason="no chromium on PATH: `apt-get install chromium`, or run "
                                                        "tools/browser_test.sh, which installs it and runs this test"),
]
ROWS = {"tae_baseline": "baseline", "tae_ta": "ta", "tae": "ta_mc"}  # Table 3: Baseline, +TA, +TA+MC
PAGE = Path(__file__).resolve().parents[1] / "docs" / "how-to" / "mlflow.md"
PRINTED = re.compile(r"tae evaluate: the cells side by side in `mlflow ui`: (\S+)")


def page_steps() -> tuple[str, str, list[str]]:
    """What the how-to page gives: the address `tae evaluate` prints, the sidebar switch of a first
    visit, and the three clicks."""
    text = PAGE.read_text(encoding="utf-8")
    (address,) = PRINTED.findall(text)
    section = text.split("## Or in three clicks", 1)[1].split("\n## ", 1)[0]
    (switch,) = re.findall(r"switch the sidebar's \*\*GenAI \| Model training\*\* to \*\*(.+?)\*\*", section)
    clicks = re.findall(r"^\d+\. \*\*(.+?)\*\*", section, flags=re.M)
    assert len(clicks) == 3, clicks
    return address, switch, clicks


@pytest.fixture(scope="module")
def table3(tmp_path_factory):
    """The Table 3 pipeline on NightSynth at the tiny budget, run by `dvc repro` in its folder; the
    repository, the address `tae evaluate` printed and each cell's AUC (`metrics/ope`)."""
    repo = copy_repository(tmp_path_factory.mktemp("study") / "repo")
    env = _env(repo)
    _run([sys.executable, "-m", "tae.cli", "compose", "--pipeline", "pipelines/table3", "budget=tiny"], repo, env)
    out = _run(["dvc", "repro"], repo / "pipelines" / "table3", env, timeout=3600).stdout
    printed = PRINTED.findall(out)
    assert printed, out[-3000:]
    scores = repo / "pipelines" / "table3" / "metrics" / "ope" / "synth" / "csrt"
    auc = {f"synth/csrt/{p.stem}": json.loads(p.read_text())["auc"] for p in scores.glob("*.json")}
    assert set(auc) == {f"synth/csrt/{e}" for e in (*ROWS, "none")}
    return repo, printed[-1], auc


def _shown(value: float) -> str:
    """A number as the UI writes it (JavaScript's shortest round-trip form: 0.5, 0, 0.2988095238095238)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def assert_rows_by_auc(page, auc: dict[str, float], variants: tuple[str, ...] = tuple(ROWS.values()),
                       timeout: float = 60.0) -> None:
    """Every cell of ``auc`` (run name -> AUC) is a row holding its AUC, the rows run from the best
    AUC down (waiting for the table to settle: it may draw the rows of the previous sort first), and
    each of ``variants`` is shown."""
    page.wait_for_text(*auc, *(_shown(v) for v in auc.values()), f"{len(auc)} matching runs")
    deadline = time.monotonic() + timeout
    while True:
        rows = {name: page.locate(name) for name in auc}
        assert all(len(found) == 1 for found in rows.values()), f"not one row per cell: {rows}"
        tops = {name: found[0][1] for name, found in rows.items()}
        order = sorted(tops, key=tops.get)
        if [auc[name] for name in order] == sorted(auc.values(), reverse=True) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert [auc[name] for name in order] == sorted(auc.values(), reverse=True), f"rows top to bottom: {order}, {auc}"
    for name, top in tops.items():
        assert any(abs(y - top) < 4 for _, y in page.locate(_shown(auc[name]))), f"{name}: AUC {_shown(auc[name])} not on its row"
    for variant in variants:
        assert page.locate(variant), f"variant {variant} not shown"


@pytest.fixture(scope="module")
def server(table3):
    """`mlflow server` over the study's database (read only here), for every test of the module."""
    with mlflow_ui(table3[0] / "mlflow.db") as base:
        yield base


def test_the_printed_address_shows_table3_by_auc(table3, server):
    _, printed, auc = table3
    assert printed == page_steps()[0], "the address docs/how-to/mlflow.md gives (experiment 1 in a new mlflow.db)"
    with chromium() as page:  # a fresh profile: what a first visit sees
        page.goto(printed.replace(UI_ADDRESS, server))
        assert_rows_by_auc(page, auc)
        assert page_steps()[2][-1] in page.text(), "the view's name"


def test_three_clicks_from_mlflow_ui_reach_the_comparison(table3, server):
    """A first visit: MLflow 3.18 opens an experiment on its GenAI pages until the browser is switched
    to "Model training" (it remembers the choice); from then on: tae, Views, the view."""
    repo, _, auc = table3
    _, switch, clicks = page_steps()
    with chromium() as page:
        page.goto(f"{server}/")
        page.wait_for_text("Recent Experiments", "tae")
        page.click(switch)  # once per browser
        page.goto(f"{server}/")
        page.wait_for_text("Recent Experiments")
        for click in clicks:
            page.click(click)
        assert_rows_by_auc(page, auc)
        assert experiment_id(repo / "mlflow.db") in page.evaluate("location.href")
