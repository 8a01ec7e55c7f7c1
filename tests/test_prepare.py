import json
from pathlib import Path

import layouts
import pytest
from omegaconf import OmegaConf

from tae.data import load_index
from tae.data.readers import READERS, read_benchmark
from tae.stages import prepare
from tae.stages.config import compose

CONF = Path(__file__).resolve().parents[1] / "conf"

# dataset config -> (fixture builder, extra overrides)
LAYOUTS = {
    "uavdark135": (lambda r: layouts.uavdark135(r, "A"), []),
    "darktrack2021": (layouts.darktrack2021, []),
    "nat2021": (layouts.nat2021, []),
    "nat2021l": (layouts.nat2021, []),
    "uav123": (layouts.sequence_folders, []),
    "otb": (layouts.sequence_folders, []),
    "darksot": (layouts.darksot, ["dataset.frames='DarkSOT_{split}/{seq}/img'", "dataset.annotation='DarkSOT_*/{seq}/{seq}.txt'",
                                  "dataset.attributes='att/{seq}.txt'", "dataset.categories=classes.txt"]),
}


def test_every_dataset_config_names_a_reader():
    names = sorted(p.stem for p in (CONF / "dataset").glob("*.yaml"))
    assert set(LAYOUTS) | {"pysot_json"} <= set(names)
    for name in names:
        cfg = OmegaConf.load(CONF / "dataset" / f"{name}.yaml")
        assert cfg.name and cfg.root and cfg.format in READERS, name


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_prepare_indexes_each_layout(tmp_path, monkeypatch, name):
    build, extra = LAYOUTS[name]
    project = tmp_path / "project"
    data = build(project / "data" / "raw" / name)
    monkeypatch.chdir(project)
    cfg = compose([f"dataset={name}", f"dataset.root={data}", *extra])
    index = prepare.run(cfg)
    assert index == project / "data" / "prepared" / name / "index.json"
    stored = json.loads(index.read_text())
    assert not Path(stored["root"]).is_absolute() and stored["name"] == name  # inside the project: relative
    bench = load_index(index)
    options = {k: v for k, v in OmegaConf.to_container(cfg.dataset).items() if k not in ("name", "format", "root")}
    direct = read_benchmark(cfg.dataset.format, root=data, **options)
    assert list(bench.sequences) == list(direct.sequences) and bench.splits == direct.splits
    for seq in direct:
        assert bench[seq.name].frames == seq.frames and bench[seq.name].frame_size == layouts.SIZE
        assert bench[seq.name].attributes == seq.attributes and bench[seq.name].category == seq.category
    report = (index.parent / "report.md").read_text()
    assert f"# Validation report: {name}" in report and f"- sequences: {len(direct)}" in report


def test_prepare_twice_is_byte_identical_and_reports(tmp_path, monkeypatch):
    project = tmp_path / "project"
    data = layouts.darktrack2021(project / "raw")
    (data / "DarkTrack2021" / "anno" / "car_1.txt").write_text("1,2,3,4\n" * 10 + "0,0,0,0\nnan,nan,nan,nan\n")
    monkeypatch.chdir(project)
    cfg = OmegaConf.create({"paths": {"prepared": "data/prepared"},
                            "dataset": {"name": "dt", "format": "darktrack2021", "root": "raw"}})
    first = prepare.run(cfg)
    outputs = {p: p.read_bytes() for p in first.parent.iterdir()}
    assert sorted(p.name for p in outputs) == ["index.json", "report.md"]  # no temp files left
    prepare.run(cfg)
    assert {p: p.read_bytes() for p in first.parent.iterdir()} == outputs
    report = (first.parent / "report.md").read_text()
    assert "- frames: 15" in report
    assert "- boxes missing: 2 (zero-size rows, w = 0 or h = 0: 1)" in report
    assert "- sequences truncated to the shorter of frames and boxes: 1" in report
    assert "| person_9 | test | - | 3 (of 3 frames, 5 boxes) | 16x12 | 0 | 0 | - |" in report
    assert "person_9: 3 frames in" in report
    assert json.loads(first.read_text())["root"] == "../../../raw/DarkTrack2021"


def test_prepare_stores_absolute_root_outside_project(tmp_path, monkeypatch):
    data = layouts.uavdark135(tmp_path / "elsewhere", "B")
    project = tmp_path / "project"
    project.mkdir()
    monkeypatch.chdir(project)
    cfg = OmegaConf.create({"paths": {"prepared": "data/prepared"},
                            "dataset": {"name": "u", "format": "uavdark135", "root": str(data)}})
    index = prepare.run(cfg)
    assert json.loads(index.read_text())["root"] == str((data / "UAVDark135_TSP_out").resolve())
    assert load_index(index)["car1"].frame(0).shape == (12, 16, 3)


def test_prepare_cli_reports_bad_input_in_one_line(tmp_path, monkeypatch, capsys):
    data = layouts.darktrack2021(tmp_path / "raw")
    (data / "DarkTrack2021" / "anno" / "car_1.txt").write_text("1,2,3,4\n1,2,three,4\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TAE_CONFIG_DIR", str(CONF))
    assert prepare.main(["dataset=darktrack2021", f"dataset.root={data}"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("tae prepare: ") and "car_1.txt:2: field 3 'three' is not a number" in err
    assert not (tmp_path / "data" / "prepared" / "darktrack2021").exists()  # no partial output
    assert prepare.main(["dataset=darktrack2021", f"dataset.root={data}", "dataset.sequences=[person_9]"]) == 0
    assert "prepared darktrack2021: 1 sequences, 3 frames, 1 warnings" in capsys.readouterr().out


def test_prepare_without_dataset_says_how(tmp_path):
    with pytest.raises(ValueError, match=r"run `tae prepare dataset=<name>`"):
        prepare.run(OmegaConf.create({"paths": {"prepared": str(tmp_path)}}))
