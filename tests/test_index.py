import json

import numpy as np
import pytest

from tae.data import Benchmark, Sequence, load_index, write_frame, write_index
from tae.errors import DataFormatError


def _bench(tmp_path):
    root = tmp_path / "bench"
    folder = root / "seqA"
    folder.mkdir(parents=True)
    frames = []
    for i in range(3):
        p = folder / f"{i + 1:04d}.png"
        write_frame(p, np.full((8, 10, 3), i * 40, np.uint8))
        frames.append(p)
    gt = np.array([[1, 2, 3, 4], [np.nan] * 4, [2.5, 2, 3, 4]])
    seq = Sequence("seqA", tuple(frames), gt, {"IV": True, "SV": False}, "Car", (10, 8), 30.0)
    return Benchmark("toy", root, {"seqA": seq}, {"test": ["seqA"]}, ("IV", "SV"))


def test_index_round_trip(tmp_path):
    bench = _bench(tmp_path)
    path = tmp_path / "index.json"
    write_index(bench, path)
    data = json.loads(path.read_text())
    entry = data["sequences"]["seqA"]
    assert entry["img_names"][0] == "seqA/0001.png" and entry["gt_rect"][1] == [None] * 4
    assert entry["attr"] == ["IV"] and entry["split"] == "test"
    loaded = load_index(path)
    seq = loaded["seqA"]
    np.testing.assert_array_equal(seq.gt, bench["seqA"].gt)
    assert seq.frame(2)[0, 0].tolist() == [80, 80, 80]
    assert loaded.split("test")[0].name == "seqA"
    assert seq.frame_size == (10, 8) and seq.category == "Car"


def test_index_refuses_escaping_paths(tmp_path):
    bench = _bench(tmp_path)
    path = tmp_path / "index.json"
    write_index(bench, path)
    data = json.loads(path.read_text())
    data["sequences"]["seqA"]["img_names"][0] = "../../etc/passwd"
    path.write_text(json.dumps(data))
    with pytest.raises(DataFormatError, match="escapes the benchmark root"):
        load_index(path)


def test_index_errors_name_the_file(tmp_path):
    with pytest.raises(DataFormatError, match="run `tae prepare` first"):
        load_index(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "tae-index/1",\n oops}')
    with pytest.raises(DataFormatError, match=r"bad.json:2: invalid JSON"):
        load_index(bad)


def test_extra_frames_round_trip(tmp_path):
    bench = _bench(tmp_path)
    seq = bench["seqA"]
    extra = tuple(p.with_name("high_" + p.name) for p in seq.frames)
    for p in extra:
        write_frame(p, np.full((8, 10, 3), 200, np.uint8))
    bench.sequences["seqA"] = Sequence(seq.name, seq.frames, seq.gt, extra_frames={"high": extra})
    write_index(bench, tmp_path / "index.json")
    loaded = load_index(tmp_path / "index.json")["seqA"]
    assert loaded.extra_frame("high", 1)[0, 0].tolist() == [200, 200, 200]
    with pytest.raises(KeyError, match="has no 'light' frames"):
        loaded.extra_frame("light", 0)
