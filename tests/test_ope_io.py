"""Strict result reading, the `tae ope` command, plots, CSV curves and paper tables."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.cli import main as tae_main
from tae.data import Benchmark, Sequence, load_index, write_index
from tae.errors import DataFormatError
from tae.evaluation import Protocol, evaluate, evaluate_folder, load_annotation_folder, read_results, read_times
from tae.evaluation.plots import plot_success_precision, write_curve_csv
from tae.evaluation.tables import TableRow, paper_table


def _write_boxes(path: Path, boxes: np.ndarray, delimiter: str = ",") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(delimiter.join(repr(float(v)) for v in row) + "\n" for row in boxes))


@pytest.fixture
def bench(tmp_path: Path) -> tuple[Path, dict[str, np.ndarray], Path, Path]:
    """An index.json with 4 sequences (attributes, categories), tracker and baseline results."""
    rng = np.random.default_rng(0)
    sequences, gts = {}, {}
    for i in range(4):
        n = 15 + i
        gt = np.column_stack([rng.uniform(10, 100, (n, 2)), rng.uniform(10, 40, (n, 2))])
        frames = tuple(tmp_path / "data" / f"s{i}" / f"{k:04d}.jpg" for k in range(n))
        sequences[f"s{i}"] = Sequence(f"s{i}", frames, gt, attributes={"dark": i < 3, "small": i == 0},
                                      category="car" if i % 2 else "boat")
        gts[f"s{i}"] = gt
    write_index(Benchmark("toy", tmp_path / "data", sequences, {"test": list(sequences)}, ("dark", "small")),
                tmp_path / "index.json")
    ours, base = tmp_path / "ours", tmp_path / "base"
    for name, gt in gts.items():
        _write_boxes(ours / f"{name}.txt", gt + rng.normal(0, 1, gt.shape))
        _write_boxes(base / f"{name}.txt", gt + rng.normal(0, 8, gt.shape))
        (ours / f"{name}_time.txt").write_text("".join(f"{t:.6f}\n" for t in rng.uniform(0.01, 0.03, len(gt))))
    return tmp_path / "index.json", gts, ours, base


def test_reading_is_strict_and_names_file_and_line(tmp_path: Path) -> None:
    gt = np.tile([1.0, 2.0, 3.0, 4.0], (3, 1))
    v4r = Protocol.preset("v4r")
    _write_boxes(tmp_path / "a.txt", gt)
    assert read_results(tmp_path, ["a"], v4r, {"a": 3})["a"].tolist() == gt.tolist()
    with pytest.raises(DataFormatError, match=r"b\.txt: missing result file for sequence 'b'"):
        read_results(tmp_path, ["b"], v4r)
    with pytest.raises(DataFormatError, match="has 3 boxes but the ground truth of 'a' has 4 frames"):
        read_results(tmp_path, ["a"], v4r, {"a": 4})
    assert len(read_results(tmp_path, ["a"], Protocol.preset("pytracking"), {"a": 4})["a"]) == 3  # padded later
    (tmp_path / "c.txt").write_text("1,2,3,4\n1,2,x,4\n1,2,3,4\n")
    with pytest.raises(DataFormatError, match=r"c\.txt:2: field 3 'x' is not a number"):
        read_results(tmp_path, ["c"], v4r)
    (tmp_path / "d.txt").write_text("1,2,3,4\n1,2,3\n")
    with pytest.raises(DataFormatError, match=r"d\.txt:2: expected x,y,w,h"):
        read_results(tmp_path, ["d"], v4r)
    (tmp_path / "e.txt").write_text("1\t2\t3\t4\n5\t6\t7\t8\n")
    with pytest.raises(DataFormatError, match=r"e\.txt:1: expected x,y,w,h \(4 field\(s\) separated by comma\)"):
        read_results(tmp_path, ["e"], v4r)  # pysot-style readers split on commas only
    assert read_results(tmp_path, ["e"], Protocol.preset("pytracking"))["e"][1].tolist() == [5, 6, 7, 8]
    (tmp_path / "f.txt").write_text("1,2,3,4\n\n1,2,3,4\n")
    with pytest.raises(DataFormatError, match=r"f\.txt:2"):
        read_results(tmp_path, ["f"], v4r)
    (tmp_path / "g.txt").write_text("nan,nan,nan,nan\r\n1, 2, 3, 4\r\n\r\n")
    g = read_results(tmp_path, ["g"], v4r)["g"]
    assert np.isnan(g[0]).all() and g[1].tolist() == [1, 2, 3, 4]
    (tmp_path / "h.txt").write_text("1,2,inf,4\n")
    with pytest.raises(DataFormatError, match=r"h\.txt:1: field 3 'inf' is infinite"):
        read_results(tmp_path, ["h"], v4r)


def test_annotation_folder_and_times(tmp_path: Path) -> None:
    (tmp_path / "anno").mkdir()
    (tmp_path / "anno" / "a.txt").write_text("1 2 3 4\nNaN NaN NaN NaN\n")
    (tmp_path / "anno" / "b.txt").write_text("1,2,3,4\n")
    (tmp_path / "anno" / "a_time.txt").write_text("0.1\n0.2\n")
    gt = load_annotation_folder(tmp_path / "anno")
    assert sorted(gt) == ["a", "b"] and np.isnan(gt["a"][1]).all()
    times = read_times(tmp_path / "anno", ["a", "b"], {"a": 2, "b": 1})
    assert list(times) == ["a"] and times["a"].tolist() == [0.1, 0.2]
    with pytest.raises(DataFormatError, match="has 2 times but sequence 'a' has 3 frames"):
        read_times(tmp_path / "anno", ["a"], {"a": 3})
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "a.txt").write_text("1;2;3;4\n")
    with pytest.raises(DataFormatError, match=r"a\.txt:1"):
        load_annotation_folder(tmp_path / "bad")


def test_cli_scores_with_baseline_plots_and_csv(bench, tmp_path: Path, capsys) -> None:
    index, gts, ours, base = bench
    out, plots = tmp_path / "metrics.json", tmp_path / "plots"
    rc = tae_main(["ope", "--annotations", str(index), "--results", str(ours), "--baseline", str(base),
                   "--out", str(out), "--plots", str(plots), "--n-bootstrap", "200"])
    assert rc == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    assert data["protocol"]["name"] == "v4r" and data["label"] == "ours"
    overall = data["overall"]
    assert overall["auc"] > 0.5 and 0 <= overall["intervals"]["auc"][0] <= overall["auc"] <= overall["intervals"]["auc"][1]
    assert overall["fps"] is not None
    assert data["attributes"]["dark"]["n_sequences"] == 3 and data["attributes"]["small"]["reported"] is False
    assert set(data["categories"]) == {"boat", "car"}
    assert data["delta"]["baseline"] == "base" and data["delta"]["overall"]["auc"]["delta"] > 0
    direct = evaluate_folder(load_index(index), ours, n_bootstrap=0)
    assert direct.summary(intervals=False)["auc"] == pytest.approx(overall["auc"], abs=1e-15)
    for stem in ("success", "precision", "norm_precision"):
        assert (plots / f"{stem}.png").stat().st_size > 0 and (plots / f"{stem}.svg").is_file()
        rows = list(csv.reader((plots / f"{stem}.csv").open()))
        assert rows[0] == ["threshold", "ours", "base"] and len(rows) == (22 if stem == "success" else 52)
    assert (plots / "success_attributes.png").is_file() and (plots / "success_categories.svg").is_file()
    assert "AUC" in capsys.readouterr().out


def test_cli_annotation_folder_rule_override_and_clear_errors(bench, tmp_path: Path, capsys) -> None:
    _, gts, ours, _ = bench
    anno = tmp_path / "anno"
    for name, gt in gts.items():
        _write_boxes(anno / f"{name}.txt", gt, "\t")
    out = tmp_path / "m.json"
    assert tae_main(["ope", "--annotations", str(anno), "--results", str(ours), "--protocol", "pysot",
                     "--rule", "first_frame=gt", "--out", str(out), "--n-bootstrap", "0"]) == 0
    data = json.loads(out.read_text())
    assert data["protocol"] == {"name": "pysot+custom", "rules": {**data["protocol"]["rules"], "first_frame": "gt"}}
    assert "intervals" not in data["overall"]
    (ours / "s1.txt").write_text("1,2,3,4\n")
    assert tae_main(["ope", "--annotations", str(anno), "--results", str(ours), "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "s1.txt: has 1 boxes but the ground truth of 's1' has 16 frames" in err
    assert not (tmp_path / "x.json").exists()


def test_paper_table_markdown_and_latex() -> None:
    base = {"DarkSOT": {"auc": 0.2991, "precision": 0.4172, "norm_precision": 0.418},
            "UAVDark135": {"auc": 0.341, "precision": 0.431, "norm_precision": 0.424}}
    ours = {"DarkSOT": {"auc": 0.3371, "precision": 0.4619, "norm_precision": 0.472},
            "UAVDark135": {"auc": 0.432, "precision": 0.551, "norm_precision": 0.547}}
    rows = [TableRow("SiamAPN++", base), TableRow("SiamAPN++(+TAE)", ours, baseline="SiamAPN++")]
    md = paper_table(rows)
    assert "| SiamAPN++ | 0.299 | - | 0.417 | - | 0.418 | - | 0.341 | - |" in md
    assert "| SiamAPN++(+TAE) | 0.337 | **3.8** | 0.462 | **4.5** | 0.472 | **5.4** | 0.432 | **9.1** | 0.551 | **12.0** |" in md
    tex = paper_table(rows, fmt="latex")
    assert r"\multicolumn{6}{c}{DarkSOT}" in tex and r"0.337 & \textbf{3.8}" in tex and tex.count(r"\\") == 4
    two = paper_table(rows, metrics=("auc", "norm_precision"), benchmarks=["DarkSOT"])
    assert two.splitlines()[0] == "| Trackers | AUC | Δ(%) | NormP. | Δ(%) |"
    exact = paper_table(rows, delta_from="exact", benchmarks=["DarkSOT"])
    assert "**3.8**" in exact
    with pytest.raises(ValueError, match="baseline row 'X'"):
        paper_table([TableRow("a", base, baseline="X")])


def test_plot_legend_is_sorted_by_score(tmp_path: Path) -> None:
    gt = {"s": np.tile([10.0, 10.0, 20.0, 20.0], (10, 1)), "t": np.tile([30.0, 30.0, 10.0, 10.0], (10, 1))}
    good = evaluate(gt, {k: v + 1 for k, v in gt.items()}, n_bootstrap=0)
    bad = evaluate(gt, {k: v + 6 for k, v in gt.items()}, n_bootstrap=0)
    paths = plot_success_precision({"bad": bad, "good": good}, tmp_path, "toy", curves=("success",))
    svg = paths[1].read_text()
    assert svg.index("good [") < svg.index("bad [")
    write_curve_csv({"bad": bad, "good": good}, tmp_path / "p.csv", "precision")
    assert (tmp_path / "p.csv").read_text().splitlines()[0] == "threshold,bad,good"


_FIELDS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.floats(-1e4, 1e4, allow_nan=False).map(lambda v: f"{v:.3f}"),
    st.integers(-10**25, 10**25).map(str),
    st.sampled_from(["nan", "NaN", "-nan", "+NAN", " nan", "inf", "-Infinity", "1e400", "1e-400", "", " ", "1e", ".", "-",
                     ".5", "5.", "+1", "1_0", "0x10", "nan(1)", "NA", "1.5d0", '"1"', "1 2", "١", "\x0c1", "1\x00", "e5"]),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(_FIELDS, min_size=1, max_size=5), min_size=1, max_size=6), st.sampled_from([1, 4]),
       st.sampled_from([",", "\t", " ", ", ", "  ", ",\t"]), st.sampled_from(["\n", "\r\n", "\r"]),
       st.sampled_from([(",",), ("\t", ","), (",", "\t", "whitespace"), ("whitespace", ",")]), st.sampled_from(["", "\n", "\n\n  "]))
def test_fast_reading_agrees_with_the_strict_parser(tmp_path_factory, rows, n_fields, sep, newline, delimiters, tail) -> None:
    """The one-call fast path returns exactly what the strict line-by-line parser returns, and
    never accepts a file the strict parser refuses (which then raises with its precise message)."""
    from tae.evaluation.results import _parse_strict, parse_numeric_file

    path = tmp_path_factory.mktemp("fast") / "r.txt"
    path.write_bytes((newline.join(sep.join(row) for row in rows) + tail).encode("utf-8"))
    try:
        strict = _parse_strict(path, path.read_bytes(), n_fields, delimiters)
    except DataFormatError as err:
        with pytest.raises(DataFormatError) as fast_err:
            parse_numeric_file(path, n_fields, delimiters)
        assert str(fast_err.value) == str(err)
        return
    fast = parse_numeric_file(path, n_fields, delimiters)
    assert fast.shape == strict.shape and fast.tobytes() == np.where(np.isnan(strict), fast, strict).tobytes()
    assert (np.isnan(fast) == np.isnan(strict)).all()


def test_many_files_are_read_together_and_a_bad_one_is_named(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    boxes = {f"s{i}": np.round(rng.uniform(0, 300, (int(rng.integers(1, 40)), 4)), 3) for i in range(6)}
    for name, b in boxes.items():
        _write_boxes(tmp_path / f"{name}.txt", b)
    (tmp_path / "s6.txt").write_text("1, 2, 3, 4\n5,6,7,8\n")  # blanks: read by the strict parser
    boxes["s6"] = np.array([[1.0, 2, 3, 4], [5, 6, 7, 8]])
    got = read_results(tmp_path, list(boxes), Protocol.preset("v4r"))
    assert all(np.array_equal(got[n], b) for n, b in boxes.items())
    (tmp_path / "s3.txt").write_text("1,2,3,4\n1,2,3,4,5\n1,2,3\n")  # right number of commas overall
    with pytest.raises(DataFormatError, match=r"s3\.txt:2: expected x,y,w,h"):
        read_results(tmp_path, list(boxes), Protocol.preset("v4r"))
