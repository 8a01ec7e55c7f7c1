import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import layouts
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.data import load_index, write_index
from tae.data.readers import (
    READERS,
    collect_report,
    get_reader,
    read_annotation,
    read_attribute_file,
    read_benchmark,
    write_pysot_json,
)
from tae.errors import ConfigError, DataFormatError

SRC = Path(__file__).resolve().parents[1] / "src"


# ------------------------------------------------------------------ annotation parser


def test_annotation_delimiters_nan_and_trailing_lines(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("1,2,3,4\n5 6\t7 8\n9\t10\t11\t12\nnan,NaN,NAN,nan\n1.5, 2.5, 3, 4\n\n  \n")
    ann = read_annotation(path)
    assert ann.boxes.shape == (5, 4)
    np.testing.assert_array_equal(ann.boxes[1], [5, 6, 7, 8])
    assert np.isnan(ann.boxes[3]).all() and ann.zero_size_rows == ()
    np.testing.assert_array_equal(ann.boxes[4], [1.5, 2.5, 3, 4])


def test_zero_size_rows_have_no_box_and_are_counted(tmp_path):
    path = layouts.annotation(tmp_path / "a.txt", np.array([[1, 2, 3, 4], [0, 0, 0, 0], [5, 5, 0, 3], [5, 5, 3, 0]]))
    ann = read_annotation(path)
    assert ann.zero_size_rows == (1, 2, 3)
    assert np.isnan(ann.boxes[1:]).all() and np.isfinite(ann.boxes[0]).all()


def test_a_negative_size_is_an_error_naming_the_line(tmp_path):
    path = layouts.annotation(tmp_path / "a.txt", np.array([[1, 2, 3, 4], [5, 5, -1, 3]]))
    with pytest.raises(DataFormatError, match=r"a.txt:2: box 5,5,-1,3 has a negative size \(w = -1\)"):
        read_annotation(path)


def test_xyxy_format(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("10,20,15,30\n3,3,3,9\n")
    ann = read_annotation(path, "xyxy")
    np.testing.assert_array_equal(ann.boxes[0], [10, 20, 5, 10])
    assert np.isnan(ann.boxes[1]).all() and ann.zero_size_rows == (1,)
    path.write_text("10,20,15,30\n9,3,3,9\n")  # x2 < x1
    with pytest.raises(DataFormatError, match=r"a.txt:2: as x,y,w,h, box 9,3,-6,6 has a negative size \(w = -6\)"):
        read_annotation(path, "xyxy")


@pytest.mark.parametrize(
    "text, message",
    [
        ("1,2,3,4\n1,2,x,4\n", r"a.txt:2: field 3 'x' is not a number \(expected 4 values x,y,w,h\)"),
        ("1,2,3,4\n1,2,3\n", r"a.txt:2: expected 4 values x,y,w,h, got 3 values"),
        ("1,2,3,4,5\n", r"a.txt:1: expected 4 values x,y,w,h, got 5 values"),
        ("1,2,3,4\n\n1,2,3,4\n", r"a.txt:2: empty line inside the file"),
        ("\n\n", r"a.txt: annotation holds no boxes"),
    ],
)
def test_annotation_errors_name_file_and_line(tmp_path, text, message):
    path = tmp_path / "a.txt"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=message):
        read_annotation(path)


def test_annotation_not_text(tmp_path):
    path = tmp_path / "a.txt"
    path.write_bytes(b"1,2,3,4\n\x81")
    with pytest.raises(DataFormatError, match=r"a.txt:2: not UTF-8 text: byte 0x81 at column 1"):
        read_annotation(path)
    path.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(DataFormatError, match=r"a.txt: UTF-16 little-endian text \(byte-order mark FF FE\); save it as UTF-8"):
        read_annotation(path)


coordinate = st.floats(-1e4, 1e4, allow_nan=False, width=32)
size = st.one_of(st.just(0.0), st.floats(0, 1e4, allow_nan=False, width=32))
finite_box = st.tuples(coordinate, coordinate, size, size).map(list)


@settings(max_examples=50, deadline=None)
@given(rows=st.lists(st.one_of(finite_box, st.just([float("nan")] * 4)), min_size=1, max_size=20),
       sep=st.sampled_from([",", " ", "\t", ", ", " \t"]))
def test_annotation_round_trip_property(tmp_path_factory, rows, sep):
    path = tmp_path_factory.mktemp("ann") / "a.txt"
    path.write_text("\n".join(sep.join(repr(float(v)) for v in row) for row in rows) + "\n")
    ann = read_annotation(path)
    expected = np.array(rows, dtype=float)
    bad = ~(np.isfinite(expected).all(1) & (expected[:, 2] > 0) & (expected[:, 3] > 0))
    expected[bad] = np.nan
    np.testing.assert_array_equal(ann.boxes, expected)
    assert len(ann.zero_size_rows) == int((np.isfinite(np.array(rows)).all(1) & bad).sum())


def test_darklabel_export(tmp_path):
    frames = layouts.frames(tmp_path / "img", 4, digits=4)
    path = tmp_path / "dl.txt"
    path.write_text("0,car,1,10,11,5,6\n2,car,1,12,13,5,6\n0,car,2,1,1,1,1\n")
    with pytest.raises(DataFormatError, match="several object ids \\(1, 2\\); choose one with object_id"):
        read_annotation(path, "darklabel", frames)
    ann = read_annotation(path, "darklabel", frames, object_id="1")
    np.testing.assert_array_equal(ann.boxes[[0, 2]], [[10, 11, 5, 6], [12, 13, 5, 6]])
    assert np.isnan(ann.boxes[[1, 3]]).all()
    path.write_text("0002.jpg,car,1,10,11,5,6\n")
    assert np.isfinite(read_annotation(path, "darklabel", frames).boxes[1]).all()
    path.write_text("4,car,1,10,11,5,6\n")
    with pytest.raises(DataFormatError, match=r"dl.txt:1: frame 4 is outside the sequence's 4 frames"):
        read_annotation(path, "darklabel", frames)
    path.write_text("1,car,1,10,11,5,6\n")
    assert np.isfinite(read_annotation(path, "darklabel", frames, first_frame=1).boxes[0]).all()


def test_attribute_files(tmp_path):
    names = ("VC", "FM", "LR", "OCC", "IV")
    path = layouts.attributes(tmp_path / "a.txt", [1, 0, 0, 1, 0], sep="\t")
    assert read_attribute_file(path, names) == {"VC": True, "FM": False, "LR": False, "OCC": True, "IV": False}
    path.write_text("1")  # UAVDark70 LAI style: one character, no newline
    assert read_attribute_file(path, ["LAI"]) == {"LAI": True}
    path.write_text("1,0,1\n")
    with pytest.raises(DataFormatError, match=r"a.txt:1: expected one row of 5 0/1 flags \(VC, FM, LR, OCC, IV\), got 3"):
        read_attribute_file(path, names)
    path.write_text("1,0,2,0,0\n")
    with pytest.raises(DataFormatError, match="a.txt:1: flags must be 0 or 1"):
        read_attribute_file(path, names)
    path.write_text("1,0,1,0,0\n1,0,1,0,0\n")
    with pytest.raises(DataFormatError, match="got 2 rows"):
        read_attribute_file(path, names)


# ------------------------------------------------------------------ benchmark layouts


@pytest.mark.parametrize("variant", ["A", "B"])
@pytest.mark.parametrize("nest", [True, False])
def test_uavdark135_both_layouts(tmp_path, variant, nest):
    root = layouts.uavdark135(tmp_path, variant, nest)
    bench = read_benchmark("uavdark135", root=root)
    assert list(bench.sequences) == ["car1", "person3_1"] and bench.splits == {"test": ["car1", "person3_1"]}
    car = bench["car1"]
    assert len(car) == 4 and car.frames[0].name == "00001.jpg" and car.frame_size == layouts.SIZE
    np.testing.assert_array_equal(car.gt, layouts.boxes(4))
    assert bench.attribute_names == ("VC", "FM", "LR", "OCC", "IV")
    assert bench["person3_1"].attribute_names == ["VC", "LR", "IV"]
    expected_root = tmp_path / "UAVDark135_TSP_out" if nest else tmp_path
    assert bench.root == expected_root


def test_uavdark135_prefers_anno_revise(tmp_path):
    root = layouts.uavdark135(tmp_path, "A", with_att=False)
    layouts.annotation(root / "UAVDark135_TSP_out" / "anno" / "car1.txt", layouts.boxes(4, 100))
    bench = read_benchmark("uavdark135", root=root)
    np.testing.assert_array_equal(bench["car1"].gt, layouts.boxes(4))
    assert bench.attribute_names == () and bench["car1"].attributes == {}


def test_darktrack2021_truncates_with_warning(tmp_path, caplog):
    root = layouts.darktrack2021(tmp_path)
    with caplog.at_level(logging.WARNING, "tae.data.readers"), collect_report() as report:
        bench = read_benchmark("darktrack2021", root=root)
    frames = bench["car_1"].frames
    assert [p.name for p in frames[:2]] == ["000001.jpg", "000002.jpg"] and frames[-1].name == "000012.jpg"
    assert len(bench["person_9"]) == 3
    assert report.truncated == {"person_9": (3, 5)}
    assert "person_9: 3 frames in" in report.warnings[0] and "but 5 boxes in" in report.warnings[0]
    assert "truncating to 3" in caplog.text


def test_numeric_frame_order(tmp_path):
    root = tmp_path / "DarkTrack2021"
    for i in (1, 2, 10, 9, 3, 4, 5, 6, 7, 8):
        layouts.frames(root / "data_seq" / "s", 1, digits=1, start=i)
    layouts.annotation(root / "anno" / "s.txt", layouts.boxes(10))
    (root / "data_seq" / "s" / "._1.jpg").write_bytes(b"AppleDouble")
    bench = read_benchmark("darktrack2021", root=tmp_path)
    assert [p.stem for p in bench["s"].frames] == [str(i) for i in range(1, 11)]


def test_nat2021_and_long_term(tmp_path):
    root = layouts.nat2021(tmp_path)
    for base in (root, root / "NAT2021_test"):
        nat = read_benchmark("nat2021", root=base)
        assert list(nat.sequences) == ["N01001", "N02001"]
    assert nat["N01001"].attribute_names == ["ARC", "LAI"] and nat["N02001"].attribute_names == ["BC", "LAI"]
    assert nat.attribute_names[6] == "LAI" and len(nat.attribute_names) == 12
    long = read_benchmark("nat2021l", root=root)
    assert list(long.sequences) == ["N04001"] and long.root == root / "NAT2021_test" / "NAT2021L"
    direct = read_benchmark("nat2021", root=root / "NAT2021_test" / "NAT2021")
    assert list(direct.sequences) == ["N01001", "N02001"]


def test_sequence_folders(tmp_path):
    root = layouts.sequence_folders(tmp_path)
    bench = read_benchmark("sequence_folders", root=root)
    assert list(bench.sequences) == ["Basketball", "bike1"]
    np.testing.assert_array_equal(bench["Basketball"].gt, layouts.boxes(3))
    np.testing.assert_array_equal(bench["bike1"].gt, layouts.boxes(2))
    layouts.attributes(root / "bike1" / "attributes.txt", [1, 0])
    with collect_report() as report:
        bench = read_benchmark("sequence_folders", root=root, attribute_names=["SV", "IV"])
    assert bench["bike1"].attribute_names == ["SV"] and bench["Basketball"].attributes == {}
    assert "1 of 2 sequences have no attribute file (Basketball)" in report.warnings[0]


def test_pysot_json_round_trip(tmp_path):
    root = layouts.sequence_folders(tmp_path)
    bench = read_benchmark("sequence_folders", root=root, attribute_names=["SV", "IV"])
    layouts.attributes(root / "bike1" / "attributes.txt", [1, 0])
    bench = read_benchmark("sequence_folders", root=root, attribute_names=["SV", "IV"])
    bench["bike1"].gt[1] = np.nan
    write_pysot_json(bench, root / "toy.json")
    raw = (root / "toy.json").read_text()
    data = json.loads(raw)
    assert set(data["bike1"]) == {"video_dir", "init_rect", "img_names", "gt_rect", "attr"}
    assert data["bike1"]["img_names"][0] == "bike1/img/000001.jpg" and data["bike1"]["attr"] == ["SV"]
    assert "NaN" in raw  # pysot-toolkit's own spelling of a missing box
    back = read_benchmark("pysot_json", root=root, attribute_names=["SV", "IV"])
    assert list(back.sequences) == ["Basketball", "bike1"] and back.splits == {"test": ["Basketball", "bike1"]}
    np.testing.assert_array_equal(back["bike1"].gt, bench["bike1"].gt)
    assert back["bike1"].frames == bench["bike1"].frames and back["bike1"].attribute_names == ["SV"]


def _json(tmp_path, entry):
    layouts.frames(tmp_path / "v" / "img", 2, digits=4)
    (tmp_path / "x.json").write_text(json.dumps({"v": entry}, indent=1))
    return tmp_path


def _entry(**changes):
    entry = {"video_dir": "v", "init_rect": [1, 2, 3, 4], "img_names": ["v/img/0001.jpg", "v/img/0002.jpg"],
             "gt_rect": [[1, 2, 3, 4], None], "attr": ["Occlusion"]}
    return entry | changes


def test_pysot_json_reads_null_boxes_and_absent(tmp_path):
    root = _json(tmp_path, _entry(gt_rect=[[1, 2, 3, 4], [2, 3, 4, 5]], absent=[1, 0]))
    with collect_report() as report:
        bench = read_benchmark("pysot_json", root=root)
    assert np.isnan(bench["v"].gt[1]).all() and bench.attribute_names == ("Occlusion",)
    assert "1 frames marked absent" in report.warnings[0]
    root = _json(tmp_path, _entry(init_rect=[1, 2, 3, 5]))
    with collect_report() as report:
        assert np.isnan(read_benchmark("pysot_json", root=root)["v"].gt[1]).all()
    assert "v: init_rect [1.0, 2.0, 3.0, 5.0] differs from gt_rect[0] [1.0, 2.0, 3.0, 4.0]" in report.warnings[0]


@pytest.mark.parametrize(
    "entry, message",
    [
        (_entry(img_names=["../../../etc/passwd", "v/img/0002.jpg"]), r"x.json: path '../../../etc/passwd' escapes the benchmark root"),
        (_entry(img_names=["/etc/passwd", "v/img/0002.jpg"]), r"x.json: path '/etc/passwd' is absolute"),
        (_entry(img_names=["v/img/0001.jpg", "v/img/0009.jpg"]), r"x.json:2: video 'v': frame .*0009.jpg does not exist"),
        (_entry(gt_rect=[[1, 2, 3], None]), r"x.json:2: video 'v': gt_rect\[0\] must be a list of 4 numbers"),
        (_entry(gt_rect=[[1, 2, "a", 4], None]), r"x.json:2: video 'v': gt_rect\[0\] holds a non-number"),
        ({"video_dir": "v"}, r"x.json:2: video 'v': expected keys video_dir, init_rect, img_names, gt_rect"),
    ],
)
def test_pysot_json_errors(tmp_path, entry, message):
    root = _json(tmp_path, entry)
    with pytest.raises(DataFormatError, match=message):
        read_benchmark("pysot_json", root=root)


def test_pysot_json_invalid_json(tmp_path):
    (tmp_path / "x.json").write_text('{"v":\n oops}')
    with pytest.raises(DataFormatError, match=r"x.json:2: invalid JSON"):
        read_benchmark("pysot_json", root=tmp_path)


DARKSOT = dict(
    frames="DarkSOT_{split}/{seq}/img",
    annotation="DarkSOT_*/{seq}/{seq}.txt",
    attributes="att/{seq}.txt",
    categories="classes.txt",
)


def test_darksot_configurable(tmp_path):
    root = layouts.darksot(tmp_path)
    with collect_report() as report:
        bench = read_benchmark("darksot", root=root, **DARKSOT)
    assert bench.splits == {"test": ["van_003"], "train": ["car_001", "people_002"]}
    assert [s.category for s in bench] == ["Car", "People", "Van"]  # README alias and case folded
    assert bench["car_001"].attribute_names == ["ARC", "BC", "CR", "TFD", "FOC", "IV"]
    assert bench["van_003"].frames[0].suffix == ".png"
    (warning,) = report.warnings
    assert "counts differ from the published DarkSOT table" in warning
    assert "split train: 2 sequences, published 192" in warning and "split test: 1 sequences, published 76" in warning


def test_darksot_split_lists_and_category_pattern(tmp_path):
    root = layouts.darksot(tmp_path)
    (root / "train.txt").write_text("car_001\npeople_002\n")
    (root / "test.txt").write_text("van_003\n")
    options = DARKSOT | {"categories": None, "category_pattern": r"^([a-z]+)_\d+$",
                         "splits": {"train": "train.txt", "test": "test.txt"}}
    with collect_report() as report:
        bench = read_benchmark("darksot", root=root, **options)
    assert bench.splits == {"test": ["van_003"], "train": ["car_001", "people_002"]}
    assert "split train: 2 sequences, published 192" in report.warnings[0]
    assert "train/Car: 1 sequences, published 46" in report.warnings[0]
    (root / "test.txt").write_text("van_003\nbus_999\n")
    with pytest.raises(DataFormatError, match=r"test.txt: split 'test' names sequence 'bus_999'"):
        read_benchmark("darksot", root=root, **options)


def test_darksot_rejects_unknown_class(tmp_path):
    root = layouts.darksot(tmp_path)
    (root / "classes.txt").write_text("car_001,Car\npeople_002,Horse\n")
    with pytest.raises(DataFormatError, match=r"classes.txt: unknown DarkSOT class 'Horse'; expected one of People"):
        read_benchmark("darksot", root=root, **DARKSOT)


def test_darksot_darklabel_annotations(tmp_path):
    root = layouts.darksot(tmp_path)
    for seq in ("car_001", "people_002"):
        (root / "DarkSOT_Train" / seq / f"{seq}.txt").write_text("0,car,1,1,2,3,4\n2,car,1,2,2,3,4\n")
    (root / "DarkSOT_Test" / "van_003" / "van_003.txt").write_text("0,van,1,1,2,3,4\n")
    bench = read_benchmark("darksot", root=root, **DARKSOT, annotation_format="darklabel", check_published_counts=False)
    assert np.isnan(bench["car_001"].gt[1]).all() and np.isfinite(bench["car_001"].gt[[0, 2]]).all()


# ------------------------------------------------------------------ bad input


def test_missing_frame_folder(tmp_path):
    root = layouts.darktrack2021(tmp_path)
    layouts.annotation(root / "DarkTrack2021" / "anno" / "car_2.txt", layouts.boxes(2))
    with pytest.raises(DataFormatError, match=r"data_seq/car_2: frame folder does not exist \(annotation .*car_2.txt"):
        read_benchmark("darktrack2021", root=root)
    with pytest.raises(DataFormatError, match=r"data_seq/car_2: frame folder does not exist"):
        read_benchmark("darktrack2021", root=root, sequences=["car_1", "car_2"])


def test_missing_annotation(tmp_path):
    root = layouts.darktrack2021(tmp_path)
    (root / "DarkTrack2021" / "anno" / "car_1.txt").unlink()
    with pytest.raises(DataFormatError, match=r"car_1: sequence 'car_1' has no annotation file \(expected .*anno/car_1.txt\)"):
        read_benchmark("darktrack2021", root=root)


def test_no_frames(tmp_path):
    root = layouts.darktrack2021(tmp_path)
    for p in (root / "DarkTrack2021" / "data_seq" / "car_1").iterdir():
        p.unlink()
    (root / "DarkTrack2021" / "data_seq" / "car_1" / "notes.txt").write_text("x")
    with pytest.raises(DataFormatError, match=r"car_1: frame folder holds no images"):
        read_benchmark("darktrack2021", root=root)


def test_unreadable_image_reported_with_path(tmp_path):
    root = layouts.darktrack2021(tmp_path)
    seq_dir = root / "DarkTrack2021" / "data_seq" / "car_1"
    good = (seq_dir / "000005.jpg").read_bytes()
    (seq_dir / "000005.jpg").write_bytes(b"not an image")
    with pytest.raises(DataFormatError, match=r"000005.jpg: not a JPEG, PNG or BMP file \(it starts with 6E 6F 74"):
        read_benchmark("darktrack2021", root=root)  # every frame is checked
    (seq_dir / "000005.jpg").write_bytes(good)
    bench = read_benchmark("darktrack2021", root=root)
    (seq_dir / "000005.jpg").write_bytes(b"not an image")  # damaged after prepare: named when read
    with pytest.raises(DataFormatError, match=r"000005.jpg: cannot decode frame: not a JPEG, PNG or BMP file"):
        bench["car_1"].frame(4)
    (seq_dir / "000001.jpg").write_bytes(b"")
    with pytest.raises(DataFormatError, match=r"000001.jpg: empty file \(0 bytes\)"):
        read_benchmark("darktrack2021", root=root)


def test_no_layout_found(tmp_path):
    with pytest.raises(DataFormatError, match=r"no frame folder found: expected one of Sequences/, sequences/, data_seq/"):
        read_benchmark("uavdark135", root=tmp_path)
    with pytest.raises(DataFormatError, match=r"benchmark root does not exist"):
        read_benchmark("darksot", root=tmp_path / "nope", **DARKSOT)


def test_patterns_may_not_escape_root(tmp_path):
    with pytest.raises(ValueError, match="must be relative to the benchmark root"):
        read_benchmark("layout", root=tmp_path, frames="../{seq}", annotation="{seq}.txt")


# ------------------------------------------------------------------ registry


def test_registry_and_lazy_entries(tmp_path, monkeypatch):
    assert READERS["nightsynth"] == "tae.data.nightsynth:build_benchmark"
    # Importing the registry must not import the (heavy) NightSynth generator.
    code = "import sys, tae.data.readers; assert 'tae.data.nightsynth' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, env=os.environ | {"PYTHONPATH": str(SRC)})
    monkeypatch.setitem(READERS, "lazy", "tae.data.readers.layout:read_darktrack2021")
    assert get_reader("lazy").__name__ == "read_darktrack2021"
    with pytest.raises(ConfigError, match="unknown dataset format 'nope'; known: darksot"):
        read_benchmark("nope", root=tmp_path)


def test_index_of_read_benchmark_round_trips(tmp_path):
    root = layouts.uavdark135(tmp_path / "data")
    bench = read_benchmark("uavdark135", root=root)
    write_index(bench, tmp_path / "index.json")
    back = load_index(tmp_path / "index.json")
    assert back["car1"].frames == bench["car1"].frames and back.splits == bench.splits
    np.testing.assert_array_equal(back["person3_1"].gt, bench["person3_1"].gt)


def test_vlut_repackaging_via_sequence_folders(tmp_path):
    # <Video>/imgs/00000001.jpg + groundtruth_rect.txt + attributes.txt (comma 0/1 vector)
    layouts.frames(tmp_path / "car1" / "imgs", 3, digits=8)
    layouts.annotation(tmp_path / "car1" / "groundtruth_rect.txt", layouts.boxes(3))
    layouts.attributes(tmp_path / "car1" / "attributes.txt", [0, 1, 0, 0, 1])
    bench = read_benchmark("sequence_folders", root=tmp_path, attribute_names=["VC", "FM", "LR", "OCC", "IV"])
    assert bench["car1"].frames[0].name == "00000001.jpg" and bench["car1"].attribute_names == ["FM", "IV"]


def test_pysot_json_option_and_image_root(tmp_path):
    layouts.frames(tmp_path / "data_seq" / "v", 2, digits=6)
    entry = _entry(img_names=["v/000001.jpg", "v/000002.jpg"])
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "Night.json").write_text(json.dumps({"v": entry}))
    bench = read_benchmark("pysot_json", root=tmp_path, json="meta/Night.json", image_root="data_seq")
    assert bench.name == "Night" and bench["v"].frames[1] == tmp_path / "data_seq" / "v" / "000002.jpg"
    with pytest.raises(DataFormatError, match=r"Night.json: path '../..' escapes the benchmark root"):
        read_benchmark("pysot_json", root=tmp_path, json="meta/Night.json", image_root="../..")
    with pytest.raises(DataFormatError, match=r"expected one pysot JSON file in the root, found 0; set json=<file>"):
        read_benchmark("pysot_json", root=tmp_path)


def test_category_map_errors(tmp_path):
    root = layouts.darksot(tmp_path)
    (root / "classes.txt").write_text("car_001,Car\nghost_9,Car\n")
    with pytest.raises(DataFormatError, match=r"classes.txt: maps sequences the benchmark does not have: ghost_9"):
        read_benchmark("darksot", root=root, **DARKSOT)
    (root / "classes.txt").write_text("car_001,Car,extra\n")
    with pytest.raises(DataFormatError, match=r"classes.txt:1: expected two fields sequence,category, got 3"):
        read_benchmark("darksot", root=root, **DARKSOT)


def test_category_pattern_for_darktrack(tmp_path):
    root = layouts.darktrack2021(tmp_path)
    bench = read_benchmark("darktrack2021", root=root, category_pattern=r"^([a-z]+)_\d+$")
    assert [s.category for s in bench] == ["car", "person"]


def test_configured_attribute_files_missing_are_warned(tmp_path):
    import shutil

    root = layouts.darksot(tmp_path)
    shutil.rmtree(root / "att")
    with collect_report() as report:
        bench = read_benchmark("darksot", root=root, **DARKSOT, check_published_counts=False)
    assert report.warnings == ["3 of 3 sequences have no attribute file (car_001, people_002, van_003)"]
    assert bench.attribute_names == () and bench["car_001"].attributes == {}


def test_published_darksot_counts_match_exactly():
    from dataclasses import replace

    from tae.data import Benchmark, Sequence
    from tae.data.readers import PUBLISHED_COUNTS
    from tae.data.readers.darksot import published_count_mismatches

    seqs, splits = {}, {"train": [], "test": []}
    for cls, counts in PUBLISHED_COUNTS.items():
        for split, count in zip(("train", "test"), counts):
            for i in range(count):
                name = f"{cls}_{split}_{i}"
                seqs[name] = Sequence(name, (Path(f"{name}.jpg"),), np.ones((1, 4)), category=cls)
                splits[split].append(name)
    bench = Benchmark("DarkSOT", Path("."), seqs, splits)
    assert len(splits["train"]) == 192 and len(splits["test"]) == 76 and len(seqs) == 268
    assert published_count_mismatches(bench) == []
    bench.sequences["Car_test_0"] = replace(seqs["Car_test_0"], category="Van")
    assert published_count_mismatches(bench) == [
        "test/Car: 17 sequences, published 18", "test/Van: 6 sequences, published 5"]


def test_nat2021_fewer_boxes_than_frames(tmp_path):
    # NAT2021 N04035: 1,624 frames but 1,598 annotation lines in published copies
    root = layouts.nat2021(tmp_path)
    layouts.annotation(root / "NAT2021_test" / "NAT2021" / "anno" / "N02001.txt", layouts.boxes(2))
    with collect_report() as report:
        bench = read_benchmark("nat2021", root=root)
    assert len(bench["N02001"]) == 2 and report.truncated == {"N02001": (4, 2)}


# ------------------------------------------------------------------ GOT-10k


def test_got10k_reads_the_train_subset_with_absent_frames_as_no_box(tmp_path):
    root = layouts.got10k(tmp_path / "GOT-10k")
    with collect_report() as report:
        bench = read_benchmark("got10k", root=root, subsets=["train"])
    assert bench.splits == {"train": [f"GOT-10k_Train_{i:06d}" for i in (1, 2, 3)]}
    seq = bench["GOT-10k_Train_000001"]
    assert len(seq) == 5 and seq.frames[0].name == "00000001.jpg"
    assert np.isnan(seq.gt[2]).all() and np.isfinite(np.delete(seq.gt, 2, axis=0)).all()
    np.testing.assert_array_equal(bench["GOT-10k_Train_000002"].gt, layouts.boxes(5, offset=1))
    assert any("train has 3 sequences, published 9335" in w for w in report.warnings)


@pytest.mark.parametrize("damage, message", [
    (lambda f: (f / "absence.label").write_text("0\n0\n"), r"absence.label: 2 values for 5 frames"),
    (lambda f: (f / "cover.label").write_text("8\n8\n9\n8\n8\n"), r"cover.label: value 9 outside 0..8"),
    (lambda f: (f / "cover.label").unlink(), r"cover.label: file does not exist"),
    (lambda f: (f / "00000005.jpg").unlink(), r"groundtruth.txt: 5 boxes for 4 frames"),
])
def test_got10k_counts_are_validated(tmp_path, damage, message):
    root = layouts.got10k(tmp_path / "GOT-10k")
    damage(root / "train" / "GOT-10k_Train_000002")
    with pytest.raises(DataFormatError, match=message):
        read_benchmark("got10k", root=root, subsets=["train"])


@pytest.mark.parametrize("listed, message", [
    ("GOT-10k_Train_000009", "lists 'GOT-10k_Train_000009', which is not a folder"),
    ("../escape", "is not a sequence folder name"),
])
def test_got10k_list_names_only_folders_of_the_subset(tmp_path, listed, message):
    root = layouts.got10k(tmp_path / "GOT-10k")
    (root / "train" / "list.txt").write_text(f"GOT-10k_Train_000001\n{listed}\n")
    with pytest.raises(DataFormatError, match=message):
        read_benchmark("got10k", root=root, subsets=["train"])
