"""Bad boxes, text encodings, damaged frames, broken config files, contradicting resumes and I/O
faults: each is one line naming the file (line, column) or key at fault, or a documented reading,
never a silent wrong result, a traceback or a partial output (the catalogue of docs/reliability.md,
section "Checked where it enters"). Each test builds its own tiny data."""

from __future__ import annotations

import codecs
import errno
import json
import logging
import os
import pickle
import re
import shutil
import subprocess
import sys
import textwrap
from functools import partial
from pathlib import Path

import layouts
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tae.data import write_frame
from tae.data.frames import check_frame, read_frame
from tae.data.readers import collect_report, read_annotation, read_benchmark
from tae.errors import DataFormatError
from tae.trackers.external import read_result_file
from tiny_benchmark import Sleepy

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
SRC = REPO / "src"


def _one_line(err: str, prog: str) -> str:
    """The single stderr line of a failed command (no traceback), without its ``tae <prog>:`` prefix."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"tae {prog}: "), err
    return lines[0][len(f"tae {prog}: "):]


def _uavdark135(tmp_path: Path, car1: str | bytes | None = None) -> Path:
    """A 2-sequence UAVDark135 (16x12 frames; car1: 4 frames); ``car1`` replaces car1's annotation."""
    root = layouts.uavdark135(tmp_path / "data", "B", nest=False, with_att=False)
    if car1 is not None:
        path = root / "anno" / "car1.txt"
        path.write_bytes(car1 if isinstance(car1, bytes) else car1.encode())
    return root


def _prepare(tmp_path: Path, root: Path, capsys, *extra: str) -> tuple[int, str, Path]:
    from tae.stages import prepare

    out = tmp_path / "prepared"
    code = prepare.main(["dataset=uavdark135", f"dataset.root={root}", f"paths.prepared={out}",
                         "++mlflow.enabled=false", *extra])
    return code, capsys.readouterr().err, out / "uavdark135"


GOOD = "1,2,4,5\n2,3,5,5\n3,4,4,5\n4,2,5,5\n"

# ------------------------------------------------------------------ boxes, through `tae prepare`


@pytest.mark.parametrize("annotation, message", [
    # the cases
    ("1,2,4,5\n2,3,-5,5\n3,4,4,5\n4,2,5,5\n",
     r"car1.txt:2: box 2,3,-5,5 has a negative size \(w = -5\); expected w, h >= 0 \(0,0,0,0 or NaN marks a frame "
     r"without a box\); \+dataset.lenient=true reads such rows as no box"),
    ("1,2,4,5\n2,3,1e30,5\n3,4,4,5\n4,2,5,5\n",
     r"car1.txt:2: box 2,3,1e\+30,5 reaches beyond 10 frame sizes of the 16x12 frame \(x in \[-160, 176\], y in "
     r"\[-120, 132\]\); are the boxes in another frame size's pixels\?"),
    ("20,3,4,5\n2,3,5,5\n3,4,4,5\n4,2,5,5\n",
     r"car1.txt:1: the first box 20,3,4,5 lies wholly outside the 16x12 frame; OPE starts every tracker from"),
    # held out
    ("1,2,4,5\n2,3,5,-1\n3,4,4,5\n4,2,5,5\n", r"car1.txt:2: box 2,3,5,-1 has a negative size \(h = -1\)"),
    ("1,2,4,5\nnan,3,5,5\n3,4,4,5\n4,2,5,5\n",
     r"car1.txt:2: box nan,3,5,5 is NaN in x only; a frame without a box is NaN in all four fields"),
    ("1,2,4,5\n2,3,5,5\n-500,4,4,5\n4,2,5,5\n", r"car1.txt:3: box -500,4,4,5 reaches beyond 10 frame sizes"),
    ("nan,nan,nan,nan\n2,3,5,5\n3,4,4,5\n4,2,5,5\n",
     r"car1.txt:1: the first frame has no box; OPE starts every tracker from it"),
    ("0,0,0,0\n2,3,5,5\n3,4,4,5\n4,2,5,5\n", r"car1.txt:1: the first frame has no box"),
])
def test_a_bad_box_is_one_line_naming_file_line_and_rule(tmp_path, capsys, annotation, message):
    code, err, out = _prepare(tmp_path, _uavdark135(tmp_path, annotation), capsys)
    assert code == 1 and re.search(message, _one_line(err, "prepare"))
    assert not out.exists()  # nothing written


def test_zero_size_rows_are_no_box_and_counted(tmp_path, capsys):
    code, _, out = _prepare(tmp_path, _uavdark135(tmp_path, "1,2,4,5\n2,3,0,5\n0,0,0,0\n4,2,5,5\n"), capsys)
    assert code == 0
    gt = json.loads((out / "index.json").read_text())["sequences"]["car1"]["gt_rect"]
    assert gt[1] == gt[2] == [None] * 4
    assert "| car1 | test | - | 4 | 16x12 | 2 | 2 | - |" in (out / "report.md").read_text()


def test_lenient_reads_lasot_style_rows_as_no_box_and_names_them(tmp_path, capsys):
    # LaSOT lion-5 frame 553 is written 1,1,-1,-1 (a fully occluded frame)
    root = _uavdark135(tmp_path, "1,2,4,5\n1,1,-1,-1\nnan,3,4,5\n4,2,5,5\n")
    code, _, out = _prepare(tmp_path, root, capsys, "+dataset.lenient=true")
    assert code == 0
    gt = json.loads((out / "index.json").read_text())["sequences"]["car1"]["gt_rect"]
    assert gt[1] == gt[2] == [None] * 4 and gt[3] == [4, 2, 5, 5]
    report = (out / "report.md").read_text()
    assert (f"{root / 'anno' / 'car1.txt'}: 2 row(s) with a negative size or NaN in some fields only read as no box "
            "(lenient): line 2, line 3") in report


def test_other_readers_apply_the_same_rules(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("10,20,15,30\n9,3,3,9\n")  # xyxy: x2 < x1
    with pytest.raises(DataFormatError, match=r"a.txt:2: as x,y,w,h, box 9,3,-6,6 has a negative size \(w = -6\)"):
        read_annotation(path, "xyxy")
    frames = layouts.frames(tmp_path / "img", 3, digits=4)
    path.write_text("0,car,1,1,2,3,4\n2,car,1,1,2,3,-6\n")  # DarkLabel
    with pytest.raises(DataFormatError, match=r"a.txt:2: frame 2: box 1,2,3,-6 has a negative size \(h = -6\)"):
        read_annotation(path, "darklabel", frames)


def _pysot(root: Path, gt_rect: str, *, bom: bool = False) -> Path:
    layouts.frames(root / "v" / "img", 2, digits=4)
    text = ('{\n"v": {"video_dir": "v", "init_rect": [1, 2, 3, 4], "img_names": ["v/img/0001.jpg", '
            f'"v/img/0002.jpg"],\n "gt_rect": {gt_rect}, "attr": []}}\n}}\n')
    (root / "x.json").write_bytes((codecs.BOM_UTF8 if bom else b"") + text.encode())
    return root


@pytest.mark.parametrize("gt_rect, message", [
    ("[[1, 2, 3, 4], [2, 3, 4, -5]]", r"x.json:2: video 'v': gt_rect\[1\]: box 2,3,4,-5 has a negative size \(h = -5\)"),
    ("[[1, 2, 3, 4], [2, 3, Infinity, 5]]", r"x.json:2: video 'v': gt_rect\[1\]: box 2,3,inf,5 is infinite"),
    ("[[1, 2, 3, 4], [2, null, 4, 5]]", r"x.json:2: video 'v': gt_rect\[1\]: box 2,nan,4,5 is NaN in y only"),
])
def test_pysot_json_boxes_name_the_video_and_row(tmp_path, gt_rect, message):
    with pytest.raises(DataFormatError, match=message):
        read_benchmark("pysot_json", root=_pysot(tmp_path, gt_rect))


def _still(root: Path, row: str, *, bom: bool = False, newline: str = "\n") -> Path:
    root.mkdir(parents=True, exist_ok=True)
    write_frame(root / "a.png", np.zeros((30, 40, 3), np.uint8))
    text = newline.join(["file,x,y,w,h", row]) + newline
    (root / "boxes.csv").write_bytes((codecs.BOM_UTF8 if bom else b"") + text.encode())
    return root


@pytest.mark.parametrize("row, message", [
    ("a.png,0,2,1e30,4", r"boxes.csv:2: box 0,2,1e\+30,4 reaches beyond 10 frame sizes of the 40x30 frame"),
    ("a.png,nan,nan,nan,nan", r"boxes.csv:2: no box \(nan,nan,nan,nan\); expected a box of finite x,y and w, h > 0"),
    ("a.png,1,2,-3,4", r"boxes.csv:2: box 1,2,-3,4 has a negative size \(w = -3\)"),
])
def test_stills_boxes_obey_the_same_rules(tmp_path, row, message):
    from tae.data.stills import read_stills

    with pytest.raises(DataFormatError, match=message):
        read_stills(_still(tmp_path / "s", row), "csv", ".", "boxes.csv", "largest")


@pytest.mark.parametrize("line, message", [
    ("3,4,-2,5", r"seq0.txt:2: box 3,4,-2,5 has a negative size \(w = -2\)"),
    ("3,4,1e9,5", r"seq0.txt:2: box 3,4,1e\+09,5 reaches beyond 10 frame sizes of the 64x48 frame"),
    ("3,nan,2,5", r"seq0.txt:2: box 3,nan,2,5 is NaN in y only"),
])
def test_replayed_results_obey_the_result_rules(tmp_path, line, message):
    path = tmp_path / "seq0.txt"
    path.write_text(f"1,2,3,4\n{line}\n0,0,0,0\nnan,nan,nan,nan\n")
    with pytest.raises(DataFormatError, match=message):
        read_result_file(path, 4, (64, 48))
    path.write_text("1,2,3,4\n3,4,0,5\n0,0,0,0\nnan,nan,nan,nan\n")  # a tracker's "lost" is kept as written
    boxes, _ = read_result_file(path, 4, (64, 48))
    np.testing.assert_array_equal(boxes[1:3], [[3, 4, 0, 5], [0, 0, 0, 0]])


def _track_argv(tmp_path: Path, *extra: str) -> list[str]:
    return ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
            f"paths.results={tmp_path / 'results'}", "track.isolate=false", "track.n_jobs=1", "track.mlflow=false",
            *extra]


def test_a_bad_replayed_file_is_named_in_the_track_summary(tmp_path, capsys):
    from tae.stages import track
    from tiny_benchmark import make_tiny_benchmark

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    imported = tmp_path / "imported"
    imported.mkdir()
    (imported / "seq0.txt").write_text("20,15,16,14\n21,-15,16,14\n22,15,-16,14\n")
    assert track.main(_track_argv(tmp_path, "tracker=external", f"tracker.results_dir={imported}")) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (f"tae track: seq0: {imported / 'seq0.txt'}:3: box 22,15,-16,14 has a negative size (w = -16); "
            "expected w, h >= 0") in err
    assert err.rstrip().splitlines()[-1].startswith("tae track: 1 sequence(s) failed: seq0 (tracebacks in ")


def test_a_hand_edited_index_is_checked_when_loaded(tmp_path, capsys):
    from tae.stages import track
    from tiny_benchmark import make_tiny_benchmark

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=2, n_frames=3)
    index = tmp_path / "prepared" / "tiny" / "index.json"
    text = index.read_text()
    edited = re.sub(r'("seq1": \{.*?"gt_rect":\[\[)[^\]]*', r"\g<1>900.0,15.5,16.0,14.0", text)
    assert edited != text
    index.write_text(edited)
    line = edited[:edited.index('"seq1": {')].count("\n") + 1
    assert track.main(_track_argv(tmp_path, "tracker=kcf")) == 1
    assert _one_line(capsys.readouterr().err, "track") == (
        f"{index}:{line}: sequence 'seq1': gt_rect[0]: box 900,15.5,16,14 reaches beyond 10 frame sizes of the 64x48 "
        "frame (x in [-640, 704], y in [-480, 528]); are the boxes in another frame size's pixels?")


# ------------------------------------------------------------------ text encodings


def test_a_byte_order_mark_and_crlf_are_read_everywhere(tmp_path, capsys):
    bom = codecs.BOM_UTF8
    root = _uavdark135(tmp_path, bom + GOOD.replace("\n", "\r\n").encode())  # the case, with CRLF
    (root / "att").mkdir()
    for seq in ("car1", "person3_1"):
        (root / "att" / f"{seq}.txt").write_bytes(bom + b"1,0,1,0,1\r\n")
    code, _, out = _prepare(tmp_path, root, capsys)
    assert code == 0
    entry = json.loads((out / "index.json").read_text())["sequences"]["car1"]
    assert entry["gt_rect"][0] == [1, 2, 4, 5] and entry["attributes"]["VC"] is True
    # pysot JSON, a stills CSV, an external result file, its time file, a result file `tae ope` reads
    assert len(read_benchmark("pysot_json", root=_pysot(tmp_path / "j", "[[1, 2, 3, 4], [2, 3, 4, 5]]", bom=True))["v"]) == 2
    from tae.data.stills import read_stills
    from tae.evaluation.results import read_boxes
    from tae.trackers.external import read_time_file

    _, stills = read_stills(_still(tmp_path / "s", "a.png,1,2,3,4", bom=True, newline="\r\n"), "csv", ".", "boxes.csv",
                            "largest")
    assert stills[0].box == (1, 2, 3, 4)
    result = tmp_path / "r.txt"
    result.write_bytes(bom + b"1,2,3,4\r\n5,6,7,8\r\n")
    assert read_result_file(result, 2)[0].tolist() == [[1, 2, 3, 4], [5, 6, 7, 8]]
    assert read_boxes(result, (",",)).tolist() == [[1, 2, 3, 4], [5, 6, 7, 8]]
    times = tmp_path / "r_time.txt"
    times.write_bytes(bom + b"0.5\r\n0.25\r\n")
    assert read_time_file(times, 2).tolist() == [0.5, 0.25]


def test_exdark_annotations_with_a_bom_are_read_and_latin1_is_refused(tmp_path):
    from tae.data.stills import read_stills

    images, annotations = tmp_path / "ExDark" / "Car", tmp_path / "ExDark_Annno" / "Car"
    images.mkdir(parents=True)
    annotations.mkdir(parents=True)
    write_frame(images / "a.png", np.zeros((30, 40, 3), np.uint8))
    anno = annotations / "a.png.txt"
    anno.write_bytes(codecs.BOM_UTF8 + b"% bbGt version=3\r\nCar 1 2 10 8 0 0 0 0 0 0 0\r\n")
    _, stills = read_stills(tmp_path, "exdark", "ExDark", "ExDark_Annno", "largest")
    assert stills[0].box == (1, 2, 10, 8) and stills[0].category == "Car"
    anno.write_bytes(b"% bbGt version=3\nCar\xe9 1 2 10 8 0 0 0 0 0 0 0\n")  # was silently replaced by U+FFFD
    with pytest.raises(DataFormatError, match=r"a.png.txt:2: not UTF-8 text: byte 0xE9 at column 4 cannot be decoded"):
        read_stills(tmp_path, "exdark", "ExDark", "ExDark_Annno", "largest")


@pytest.mark.parametrize("data, message", [
    (GOOD.encode("utf-16"), r"car1.txt: UTF-16 little-endian text \(byte-order mark FF FE\); save it as UTF-8"),
    (codecs.BOM_UTF16_BE + GOOD.encode("utf-16-be"), r"car1.txt: UTF-16 big-endian text \(byte-order mark FE FF\)"),
    (GOOD.encode("utf-32"), r"car1.txt: UTF-32 little-endian text \(byte-order mark FF FE 00 00\)"),
    (GOOD.encode("utf-16-le"), r"car1.txt:1: holds a NUL byte, which no text file has \(UTF-16 without a byte-order "
                               r"mark, or a binary file\?\); save it as UTF-8"),
    (b"1,2,4,5\n2,3,5,5\n3,4,4,5 \xa0\n4,2,5,5\n",
     r"car1.txt:3: not UTF-8 text: byte 0xA0 at column 9 cannot be decoded \(invalid start byte; a Latin-1, GBK or "
     r"other legacy encoding\?\); save it as UTF-8"),
])
def test_another_encoding_is_one_line_naming_the_file_and_the_problem(tmp_path, capsys, data, message):
    code, err, out = _prepare(tmp_path, _uavdark135(tmp_path, data), capsys)
    assert code == 1 and re.search(message, _one_line(err, "prepare")) and not out.exists()


def test_a_latin1_split_list_names_line_and_column(tmp_path):
    root = _uavdark135(tmp_path)
    (root / "test.txt").write_bytes(b"car1\nperson3_1 # caf\xe9\n")
    with pytest.raises(DataFormatError, match=r"test.txt:2: not UTF-8 text: byte 0xE9 at column 16 cannot be decoded"):
        read_benchmark("uavdark135", root=root, splits={"test": "test.txt"})


# ------------------------------------------------------------------ frames


def _damaged(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "cut_in_data":
        path.write_bytes(data[:-2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "text":
        path.write_text("<html>404 Not Found</html>")
    elif how == "resized":
        write_frame(path, np.zeros((24, 32, 3), np.uint8))


@pytest.mark.parametrize("how, message", [
    ("truncated", r"00003.jpg: truncated JPEG: the file ends inside its header, before any image data \(\d+ bytes\)"),
    ("cut_in_data", r"00003.jpg: truncated JPEG: its image data has no end-of-image marker FF D9 \(\d+ bytes\)"),
    ("empty", r"00003.jpg: empty file \(0 bytes\)"),
    ("text", r"00003.jpg: not a JPEG, PNG or BMP file \(it starts with 3C 68 74 6D 6C 3E 34 30\)"),
    ("resized", r"00003.jpg: frame of sequence 'car1' is 32x24, expected 16x12 like the sequence's first frame"),
])
def test_a_damaged_frame_in_the_middle_fails_prepare_naming_it(tmp_path, capsys, how, message):
    root = _uavdark135(tmp_path)
    _damaged(root / "data_seq" / "car1" / "00003.jpg", how)
    code, err, out = _prepare(tmp_path, root, capsys)
    assert code == 1 and re.search(message, _one_line(err, "prepare")) and not out.exists()


@pytest.mark.parametrize("ext, message", [
    (".png", r"truncated PNG: no IEND chunk at its end"),
    (".bmp", r"truncated BMP: \d+ of the \d+ bytes its header declares"),
])
def test_truncated_png_and_bmp_frames_are_named(tmp_path, ext, message):
    path = tmp_path / f"a{ext}"
    write_frame(path, np.full((30, 40, 3), 7, np.uint8))
    assert check_frame(path) == (40, 30)
    _damaged(path, "truncated")
    for check in (check_frame, read_frame):
        with pytest.raises(DataFormatError, match=rf"a{re.escape(ext)}: .*{message}"):
            check(path)


@settings(max_examples=20, deadline=None)
@given(width=st.integers(1, 300), height=st.integers(1, 300), ext=st.sampled_from([".jpg", ".png", ".bmp"]),
       progressive=st.booleans())
def test_the_header_check_reads_the_size_pil_reads(tmp_path_factory, width, height, ext, progressive):
    import cv2

    from tae.data.frames import image_size

    path = tmp_path_factory.mktemp("frame") / f"f{ext}"
    flags = [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)] if ext == ".jpg" else []
    cv2.imwrite(str(path), np.full((height, width, 3), 90, np.uint8), flags)
    assert check_frame(path) == image_size(path) == (width, height)


def test_verify_frames_decode_finds_damage_the_header_check_cannot(tmp_path, capsys):
    root = _uavdark135(tmp_path)
    frame = root / "data_seq" / "car1" / "00002.jpg"
    png = frame.with_suffix(".png")  # a PNG whose compressed data is damaged but whose end is intact
    frame.unlink()
    y, x = np.mgrid[0:12, 0:16]
    write_frame(png, np.stack([x * 9, y * 13, x + y], -1).astype(np.uint8))
    data = bytearray(png.read_bytes())
    start = data.index(b"IDAT") + 8
    data[start:start + 6] = bytes(b ^ 0xFF for b in data[start:start + 6])
    png.write_bytes(bytes(data))
    assert _prepare(tmp_path, root, capsys)[0] == 0
    code, err, _ = _prepare(tmp_path, root, capsys, "+dataset.verify_frames=decode")
    assert code == 1 and re.search(r"00002.png: cannot decode frame: ", _one_line(err, "prepare"))
    code, err, _ = _prepare(tmp_path, root, capsys, "+dataset.verify_frames=full")
    assert code == 2 and _one_line(err, "prepare").startswith("dataset.verify_frames=full: expected header (every")


def test_a_frame_damaged_after_prepare_is_named_in_the_track_summary(tmp_path, capsys):
    from tae.stages import track
    from tiny_benchmark import make_tiny_benchmark

    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=2, n_frames=4)
    _damaged(bench["seq1"].frames[2], "truncated")
    assert track.main(_track_argv(tmp_path, "tracker=kcf")) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (f"tae track: seq1: {bench['seq1'].frames[2]}: cannot decode frame: truncated PNG: no IEND chunk at its "
            "end") in err
    assert err.rstrip().splitlines()[-1].startswith("tae track: 1 sequence(s) failed: seq1 (tracebacks in ")


# ------------------------------------------------------------------ configuration files and sweeps


@pytest.mark.parametrize("text, message", [
    ("train:\n  epochs: 3\n   batch_size: 4\n",
     r"params.yaml:3:14: mapping values are not allowed here \(a key indented unlike the keys beside it, or a value "
     r"holding ': ' that needs quotes\); expected YAML of key: value lines"),
    ("train:\n\tepochs: 3\n", r"params.yaml:2:1: found character '\\t' that cannot start any token \(while scanning "
                              r"for the next token; YAML indents with spaces, not tabs\)"),
    ("train:\n  epochs: 3\n  epochs: 4\n", r"params.yaml:3:3: found duplicate key epochs \(while constructing a "
                                           r"mapping from line 2, column 3\)"),
    ("seed: [1, 2\n", r"params.yaml:2:1: expected ',' or '\]', but got '<stream end>' \(while parsing a flow "
                      r"sequence from line 1, column 7\)"),
    ("- train\n- track\n", r"params.yaml: expected a mapping of settings \(a params.yaml composed by `tae compose`\), "
                           r"got a list"),
    ("", r"params.yaml: expected a mapping of settings .*got an empty file"),
])
def test_a_broken_params_file_is_one_line_with_line_and_column(tmp_path, capsys, text, message):
    from tae.stages import track

    params = tmp_path / "params.yaml"
    params.write_text(text)
    assert track.main(["--params", str(params)]) == 2
    assert re.search(message, _one_line(capsys.readouterr().err, "track"))


def test_a_params_file_in_latin1_or_with_a_dangling_interpolation(tmp_path, capsys):
    from tae.stages import track

    params = tmp_path / "params.yaml"
    params.write_bytes(b"note: caf\xe9\n")
    assert track.main(["--params", str(params)]) == 1
    assert _one_line(capsys.readouterr().err, "track").startswith(f"{params}:1: not UTF-8 text: byte 0xE9 at column 10")
    params.write_text((REPO / "params.yaml").read_text().replace("prepared: data/prepared", "prepared: ${paths.nosuch}"))
    assert track.main(["--params", str(params)]) == 2
    assert _one_line(capsys.readouterr().err, "track") == (
        f"{params}: paths.prepared=${{paths.nosuch}}: Interpolation key 'paths.nosuch' not found")


def test_a_yaml_error_in_a_config_group_file_is_one_line(tmp_path, capsys, monkeypatch, hydra_logging):
    from tae.stages import track

    conf = tmp_path / "conf"
    shutil.copytree(REPO / "conf", conf)
    (conf / "dataset" / "mine.yaml").write_text("name: mine\nformat: layout\n  root: /data\n")
    monkeypatch.setenv("TAE_CONFIG_DIR", str(conf))
    monkeypatch.chdir(tmp_path)
    for argv in (["dataset=mine"], ["-m", "dataset=mine,synth"]):
        assert track.main(argv) == 2
        assert _one_line(capsys.readouterr().err, "track") == (
            f"{conf / 'dataset' / 'mine.yaml'}:3:7: mapping values are not allowed here (a key indented unlike the "
            "keys beside it, or a value holding ': ' that needs quotes); expected YAML of key: value lines")


@pytest.fixture
def hydra_logging():
    """Put logging back as it was after an in-process ``hydra.main`` (which configures it for the
    process, with handlers on the captured stderr of the test and other loggers disabled)."""
    loggers = [logging.root, *(v for v in logging.Logger.manager.loggerDict.values() if isinstance(v, logging.Logger))]
    saved = [(lg, lg.handlers[:], lg.level, lg.propagate, lg.disabled) for lg in loggers]
    yield
    for lg, handlers, level, propagate, disabled in saved:
        lg.handlers[:], lg.level, lg.propagate, lg.disabled = handlers, level, propagate, disabled


@pytest.mark.parametrize("sweep, message", [
    # the case: a bad value in a sweep (Hydra first names the job's overrides, then the one line)
    (["track.n_jobs=0,1"], "track.n_jobs=0: expected an integer >= 1"),
    (["track.nosuch=0,1"], "track.nosuch=0,1: unknown key 'nosuch' in track (keys: channel_order, device, "),
    (["track.n_jobs=1,"], "override 'track.n_jobs=1,': mismatched input '<EOF>' expecting "),
    (["enhancer=gamma,nosuch"], "enhancer=nosuch: no such option in group 'enhancer' (available: clahe, "),
])
def test_a_bad_sweep_ends_in_one_line_without_hydras_traceback(tmp_path, capsys, monkeypatch, hydra_logging, sweep,
                                                               message):
    from tae.stages import track

    monkeypatch.chdir(tmp_path)  # Hydra writes the sweep's folders here
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.delenv("TAE_DEBUG", raising=False)
    assert track.main(["-m", *sweep, f"paths.prepared={tmp_path / 'none'}"]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if not line.startswith("Error executing job with overrides")]
    assert "Traceback" not in err and "HYDRA_FULL_ERROR" not in err and len(lines) == 1, err
    assert lines[0].startswith(f"tae track: {message}")
    assert "HYDRA_FULL_ERROR" not in os.environ


def test_tae_debug_adds_the_traceback_to_the_one_line(tmp_path, capsys, monkeypatch):
    from tae.stages import track

    params = tmp_path / "params.yaml"
    params.write_text("- a\n")
    monkeypatch.setenv("TAE_DEBUG", "1")
    assert track.main(["--params", str(params)]) == 2
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "tae.errors.ConfigError" in err
    assert err.rstrip().splitlines()[-1].startswith(f"tae track: {params}: expected a mapping of settings")


# ------------------------------------------------------------------ resume that contradicts the checkpoint


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A 2-epoch TAE training on the toy benchmark (its ``last.ckpt``), copied per test."""
    from tae.stages import train
    from toy_benchmark import build_toy_benchmark

    base = tmp_path_factory.mktemp("trained")
    toy = build_toy_benchmark(base / "toy", with_high=True)
    argv = _train_argv(base, toy)
    assert train.main(argv) == 0
    return base, toy


def _train_argv(base: Path, toy: Path, *extra: str) -> list[str]:
    return [f"train.index={toy}", f"paths.models={base}/models", f"paths.metrics={base}/metrics", "train.epochs=2",
            "train.batch_size=4", "train.num_workers=0", "train.data.crop_size=32", "train.data.frame_stride=3",
            "train.data.val_fraction=0", "train.data.samples_per_epoch=4", "train.crop_metrics.split=null",
            "train.mlflow.enabled=false", "trainer.enable_progress_bar=false", *extra]


@pytest.mark.parametrize("extra, message", [
    # the case
    (["train.epochs=1"], "train.epochs=1: {ckpt} has already trained 2 epoch(s); resume=true continues a run up to "
                         "train.epochs (ask for more than 2), or resume=false trains anew"),
    (["train.epochs=2"], "train.epochs=2: {ckpt} has already trained 2 epoch(s)"),
    (["train.epochs=5", "+train.steps=1"], "train.steps=1: {ckpt} has already trained 2 step(s)"),
    (["train.epochs=5", "model.target_aware=false"],
     "resume=true: {ckpt} was trained with other settings: model.target_aware=true (now false); resume with the "
     "settings it was trained with, or resume=false to train anew"),
    (["train.epochs=5", "train.batch_size=2", "train.data.crop_size=48"],
     "resume=true: {ckpt} was trained with other settings: train.batch_size=4 (now 2), train.data.crop_size=32 (now 48)"),
    (["train.epochs=5", "train.optim.lr=0.5"], "resume=true: {ckpt} was trained with other settings: train.optim.lr="),
])
def test_resume_against_the_checkpoint_is_one_line_saying_which(tmp_path, capsys, trained, extra, message):
    from tae.stages import train

    base, toy = trained
    shutil.copytree(base / "models", tmp_path / "models")
    ckpt = tmp_path / "models" / "tae" / "last.ckpt"
    before = ckpt.read_bytes()
    capsys.readouterr()
    assert train.main(_train_argv(tmp_path, toy, "resume=true", *extra)) == 2
    assert _one_line(capsys.readouterr().err, "train").startswith(message.format(ckpt=ckpt))
    assert ckpt.read_bytes() == before and not (tmp_path / "metrics").exists()  # nothing overwritten


def test_resume_without_a_checkpoint_says_it_starts_anew(tmp_path, caplog, trained):
    from tae.stages import train

    _, toy = trained
    with caplog.at_level("INFO"):
        assert train.main(_train_argv(tmp_path, toy, "resume=true", "train.epochs=1")) == 0
    assert f"resume=true: no {tmp_path / 'models' / 'tae' / 'last.ckpt'} yet; training from the start" in caplog.text


# ------------------------------------------------------------------ I/O faults, workers


def test_a_full_disk_while_tracking_is_one_line_per_sequence(tmp_path, capsys, monkeypatch):
    import pathlib

    from tae.stages import track
    from tiny_benchmark import make_tiny_benchmark

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=2, n_frames=3)
    results = tmp_path / "results" / "tiny" / "kcf" / "none"
    real = pathlib.Path.write_bytes

    def full(self, data):
        if results in self.parents:
            raise OSError(errno.ENOSPC, "No space left on device")  # what write(2) says: no file name
        return real(self, data)

    monkeypatch.setattr(pathlib.Path, "write_bytes", full)
    assert track.main(_track_argv(tmp_path, "tracker=kcf")) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for seq in ("seq0", "seq1"):
        assert (f"tae track: {seq}: {results / 'timing' / f'{seq}.json'}: No space left on device (the disk is full; "
                "free space and rerun: finished work is kept)") in err
    lines = err.rstrip().splitlines()
    assert lines[-2] == (f"tae track: {results / 'summary.json'}: No space left on device (the disk is full; free "
                         "space and rerun: finished work is kept)")
    assert lines[-1] == ("tae track: 2 sequence(s) failed: seq0, seq1 (tracebacks not kept: "
                         f"{results / 'failures.log'} could not be written)")
    assert not list(results.rglob("*.tmp")) and not list(results.glob("seq*.txt"))


def test_a_file_that_cannot_be_read_is_one_line_with_the_errno_meaning(tmp_path, capsys, monkeypatch):
    import pathlib

    root = _uavdark135(tmp_path)
    denied = root / "anno" / "car1.txt"
    real = pathlib.Path.read_bytes

    def no_access(self):
        if self == denied:  # tests run as root, whom chmod does not stop
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(pathlib.Path, "read_bytes", no_access)
    code, err, _ = _prepare(tmp_path, root, capsys)
    assert code == 1 and _one_line(err, "prepare") == (
        f"{denied}: Permission denied (no permission; fix the permissions of the file or folder, or point the paths "
        "elsewhere)")


def test_a_full_disk_while_saving_a_checkpoint_names_it(tmp_path):
    script = textwrap.dedent("""
        import resource, signal, sys, torch
        from tae.errors import exit_status
        from tae.training.checkpoints import AtomicCheckpointIO
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # past the limit a write fails (EFBIG), as on a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
        save = lambda: AtomicCheckpointIO().save_checkpoint({"state_dict": {"w": torch.zeros(20000)}, "epoch": 0,
                                                             "global_step": 1}, sys.argv[1])
        sys.exit(exit_status("train", save))
    """)
    env = {**os.environ, "PYTHONPATH": str(SRC), "PYTHONDONTWRITEBYTECODE": "1"}
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path / "last.ckpt")], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1 and _one_line(proc.stderr, "train") == f"{tmp_path / 'last.ckpt'}: File too large"
    assert list(tmp_path.iterdir()) == []


class Broken(Sleepy):
    """A tracker with a bug."""

    def _init(self, frame_rgb, box):
        raise RuntimeError("an index out of range")


def test_reasons_tell_bugs_and_dead_workers_from_bad_input(tmp_path):
    from tae.trackers.runner import TrackJob, run_tracking
    from tiny_benchmark import KilledOn, make_tiny_benchmark

    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=2, n_frames=3)
    out = tmp_path / "out"
    outcome = run_tracking([TrackJob(bench["seq0"], out, partial(Broken, 0.0)),
                            TrackJob(bench["seq1"], out, partial(KilledOn, "seq1"))], out, {}, n_jobs=1, threads=1)
    assert outcome.reasons["seq0"] == ("RuntimeError: an index out of range (a bug in tae; its traceback is in "
                                       "failures.log)")
    assert outcome.reasons["seq1"].startswith("its worker process died (killed, out of memory, or a crash in native")
    assert "Traceback" in (out / "failures.log").read_text()


def test_data_errors_survive_the_trip_back_from_a_worker():
    err = DataFormatError("/data/a.txt", "box 1,2,-3,4 has a negative size", line=7)
    back = pickle.loads(pickle.dumps(err))  # joblib and submitit launchers send a job's exception back
    assert type(back) is DataFormatError and str(back) == str(err) and back.line == 7 and back.path == err.path


def test_read_benchmark_reports_every_zero_size_row(tmp_path):
    root = _uavdark135(tmp_path, "1,2,4,5\n2,3,0,5\n3,4,4,5\n4,2,5,5\n")
    with collect_report() as report:
        read_benchmark("uavdark135", root=root)
    assert report.zero_size_rows == {"car1": 1}
