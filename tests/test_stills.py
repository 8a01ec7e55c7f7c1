"""`stills`: sequences from annotated still images (virtual camera, box through the homography)."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path

from tae.data import load_index, read_frame
from tae.data.frames import write_frame
from tae.data.readers import READERS, collect_report, read_benchmark
from tae.data.stills import add_sensor_noise, build_stills, read_stills
from tae.errors import DataFormatError
from tae.stages import prepare
from tae.stages.config import compose

TARGET = (255, 0, 255)  # a colour nothing else in the test images has


def _image(path: Path, size: tuple[int, int], box: tuple[int, int, int, int], seed: int) -> None:
    """A textured grey image with a magenta rectangle at ``box``."""
    rng = np.random.default_rng(seed)
    w, h = size
    image = np.repeat(rng.integers(40, 160, (h // 8 + 1, w // 8 + 1, 1), dtype=np.uint8), 3, axis=2)
    image = np.kron(image, np.ones((8, 8, 1), np.uint8))[:h, :w].copy()
    x, y, bw, bh = box
    image[y : y + bh, x : x + bw] = TARGET
    write_frame(path, image)


def _stills(root: Path, rows=((400, 240, (180, 100, 30, 20)), (320, 200, (10, 150, 24, 30)), (360, 240, (300, 20, 40, 40)))) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    lines = ["file,x,y,w,h,width,height"]
    for k, (w, h, box) in enumerate(rows):
        _image(root / f"img_{k}.png", (w, h), box, k)
        lines.append(f"img_{k}.png,{box[0]},{box[1]},{box[2]},{box[3]},{w},{h}")
    (root / "boxes.csv").write_text("\n".join(lines) + "\n")
    return root


def _target_bounds(frame: np.ndarray) -> np.ndarray | None:
    mask = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] > 200)
    if mask.sum() < 4:
        return None
    ys, xs = np.nonzero(mask)
    return np.array([xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()], float)


LEVEL = {"noise": 0.0, "max_yaw_deg": 0.0, "tilt": 0.0}  # axis-aligned views without noise


def test_box_follows_the_camera(tmp_path):
    bench = build_stills(_stills(tmp_path / "src"), tmp_path / "out", preset="tiny", length=20, p_out_of_view=0.0, **LEVEL)
    assert len(bench) == 3 and all(len(s) == 20 and s.frame_size == (160, 90) for s in bench)
    assert bench.splits == {"test": [s.name for s in bench]}
    for seq in bench:
        assert np.isfinite(seq.gt).all()
        for t in range(0, 20, 3):
            seen = _target_bounds(seq.frame(t))
            assert seen is not None, (seq.name, t)
            np.testing.assert_allclose(seq.gt[t], seen, atol=1.5)


def test_rotated_views_keep_the_box_around_the_target(tmp_path):
    bench = build_stills(_stills(tmp_path / "src"), tmp_path / "out", preset="tiny", length=16, noise=0.0, max_yaw_deg=30.0)
    for seq in bench:
        assert np.isfinite(seq.gt[0]).all()
        x, y, w, h = seq.gt[0]
        assert 0 <= x and 0 <= y and x + w <= 160 and y + h <= 90
        for t in np.flatnonzero(np.isfinite(seq.gt).all(axis=1)):
            seen = _target_bounds(seq.frame(t))
            if seen is None:
                continue
            bx, by, bw, bh = seq.gt[t]  # the target's pixels lie inside the (axis-aligned, rotated) box
            assert seen[0] >= bx - 1.5 and seen[1] >= by - 1.5
            assert seen[0] + seen[2] <= bx + bw + 1.5 and seen[1] + seen[3] <= by + bh + 1.5


def test_out_of_view_frames_have_no_box(tmp_path):
    # Small views of the image leave room for the camera to lose the target (the view stays inside the image).
    bench = build_stills(_stills(tmp_path / "src"), tmp_path / "out", preset="tiny", length=40, p_out_of_view=1.0,
                         view_fraction=[0.2, 0.25], **LEVEL)
    absent = [(s, t) for s in bench for t in np.flatnonzero(~np.isfinite(s.gt).all(axis=1))]
    assert absent, "an excursion should take some target out of view"
    for seq, t in absent:
        seen = _target_bounds(seq.frame(t))
        assert seen is None or seen[2] * seen[3] < 0.1 * np.prod(seq.gt[0, 2:])
    text = (tmp_path / "out" / "anno" / f"{absent[0][0].name}.txt").read_text().splitlines()
    assert "nan,nan,nan,nan" in text


def _tree_bytes(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file() and p.name != "stills.json"}


def test_deterministic_resumable_and_read_as_uavdark135(tmp_path):
    src = _stills(tmp_path / "src")
    first = build_stills(src, tmp_path / "a", preset="tiny", seed=3)
    build_stills(src, tmp_path / "b", preset="tiny", seed=3)
    assert _tree_bytes(tmp_path / "a") == _tree_bytes(tmp_path / "b")
    other = build_stills(src, tmp_path / "c", preset="tiny", seed=4)
    assert not np.array_equal(other[first.split("test")[0].name].gt, first.split("test")[0].gt)
    # A killed run: one sequence lost its marker and frames; a rerun redoes only that one.
    name = first.split("test")[1].name
    (tmp_path / "a" / "meta" / f"{name}.json").unlink()
    for p in (tmp_path / "a" / "data_seq" / name).iterdir():
        p.unlink()
    build_stills(src, tmp_path / "a", preset="tiny", seed=3)
    assert _tree_bytes(tmp_path / "a") == _tree_bytes(tmp_path / "b")
    assert json.loads((tmp_path / "a" / "stills.json").read_text())["complete"] is True
    # Any UAVDark135 reader reads the layout.
    again = read_benchmark("uavdark135", root=tmp_path / "a")
    assert list(again.sequences) == list(first.sequences)
    for seq in first:
        np.testing.assert_array_equal(again[seq.name].gt, seq.gt)
        assert again[seq.name].frames == seq.frames and seq.frames[0].name == "00001.png"


def test_changed_parameters_regenerate_and_foreign_folders_are_refused(tmp_path):
    src = _stills(tmp_path / "src")
    build_stills(src, tmp_path / "a", preset="tiny")
    bench = build_stills(src, tmp_path / "a", preset="tiny", length=8)
    assert all(len(s) == 8 for s in bench)
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "keep.txt").write_text("x")
    with pytest.raises(DataFormatError, match="not empty"):
        build_stills(src, tmp_path / "foreign", preset="tiny")


def test_noise_is_fresh_per_frame_and_scales_with_strength():
    flat = np.full((64, 64, 3), 40, np.uint8)
    rng = np.random.default_rng(0)
    a, b = add_sensor_noise(flat, 1.0, 4000, 1.5, rng), add_sensor_noise(flat, 1.0, 4000, 1.5, rng)
    assert not np.array_equal(a, b)
    weak = add_sensor_noise(flat, 0.3, 4000, 1.5, np.random.default_rng(0)).astype(float).std()
    assert 0 < weak < a.astype(float).std()
    assert add_sensor_noise(flat, 0.0, 4000, 1.5, rng) is flat
    assert abs(a.astype(float).mean() - 40) < 1.0


@pytest.mark.parametrize(
    ("csv", "message"),
    [
        ("file,x,y,w\nimg_0.png,1,2,3\n", "header lacks column"),
        ("file,x,y,w,h\nimg_0.png,1,2,a,4\n", r"boxes.csv:2: expected numbers"),
        ("file,x,y,w,h\nimg_0.png,1,2,0,4\n", r"boxes.csv:2: box 1,2,0,4 has zero size; expected a box"),
        ("file,x,y,w,h\nimg_0.png,1000,2,3,4\n", "outside"),
        ("file,x,y,w,h\nmissing.png,1,2,3,4\n", "does not exist"),
        ("file,x,y,w,h\n../outside.png,1,2,3,4\n", "escapes"),
        ("file,x,y,w,h\nimg_0.png,1,2,3,4\nimg_0.png,1,2,3,4\n", r"boxes.csv:3: image 'img_0.png' is listed twice"),
        ("file,x,y,w,h,width,height\nimg_0.png,1,2,3,4,10,10\n", "differ from the image"),
    ],
)
def test_bad_csv_names_file_and_line(tmp_path, csv, message):
    src = _stills(tmp_path / "src")
    (src / "boxes.csv").write_text(csv)
    with pytest.raises(DataFormatError, match=message):
        read_stills(src, "csv", ".", "boxes.csv", "largest")


def test_exdark_annotations_pick_an_object(tmp_path):
    root = tmp_path / "exdark"
    (root / "ExDark" / "Car").mkdir(parents=True)
    (root / "ExDark_Annno" / "Car").mkdir(parents=True)
    _image(root / "ExDark" / "Car" / "2015_00001.png", (200, 120), (20, 30, 40, 20), 0)
    _image(root / "ExDark" / "Car" / "2015_00002.png", (200, 120), (50, 40, 30, 30), 1)
    (root / "ExDark_Annno" / "Car" / "2015_00001.png.txt").write_text(
        "% bbGt version=3\nCar 20 30 40 20 0 0 0 0 0 0 0\nPeople 100 10 10 30 0 0 0 0 0 0 0\n")
    (root / "ExDark_Annno" / "Car" / "2015_00002.png.txt").write_text("% bbGt version=3\nCar 50 40 30 30 0 0 0 0 0 0 0\n")
    _, largest = read_stills(root, "exdark", "ExDark", "ExDark_Annno", "largest")
    assert [(s.file, s.box, s.category) for s in largest] == [
        ("Car/2015_00001.png", (20.0, 30.0, 40.0, 20.0), "Car"), ("Car/2015_00002.png", (50.0, 40.0, 30.0, 30.0), "Car")]
    with collect_report() as report:
        _, people = read_stills(root, "exdark", "ExDark", "ExDark_Annno", "people")
    assert [(s.file, s.box) for s in people] == [("Car/2015_00001.png", (100.0, 10.0, 10.0, 30.0))]
    assert any("1 annotated images have no 'people' object" in w for w in report.warnings)
    bench = build_stills(root, tmp_path / "out", preset="tiny", annotation_format="exdark", images="ExDark",
                         annotations="ExDark_Annno")
    assert list(bench.sequences) == ["Car_2015_00001", "Car_2015_00002"]
    assert {s.category for s in bench} == {"Car"}
    (root / "ExDark_Annno" / "Car" / "2015_00002.png.txt").write_text("Car 50 40 30 30\n")
    with pytest.raises(DataFormatError, match=r"2015_00002.png.txt:1: expected the header"):
        read_stills(root, "exdark", "ExDark", "ExDark_Annno", "largest")


def test_prepare_stills(tmp_path, monkeypatch):
    assert "stills" in READERS
    project = tmp_path / "project"
    src = _stills(tmp_path / "photos")
    project.mkdir()
    monkeypatch.chdir(project)
    cfg = compose(["dataset=stills", f"dataset.root={src}", "dataset.preset=tiny", "dataset.category_pattern=null",
                   "dataset.n_jobs=1"])
    index = prepare.run(cfg)
    bench = load_index(index)
    assert len(bench) == 3 and all(len(s) == 12 for s in bench)
    assert (project / "data" / "stills" / "tiny" / "data_seq" / "img_0" / "00001.png").is_file()
    assert bench["img_0"].frames[0] == project / "data" / "stills" / "tiny" / "data_seq" / "img_0" / "00001.png"


def test_shared_night_frames(tmp_path):
    """Three of the real night frames (linked, not copied) as a tiny stills benchmark."""
    frames = shared_path("data", "night_frames")
    _, stills = read_stills(frames, "csv", ".", "boxes.csv", "largest")
    assert len(stills) == 20 and all(s.size in ((3840, 2160), (1920, 1080)) for s in stills)
    root = tmp_path / "night"
    root.mkdir()
    rows = (frames / "boxes.csv").read_text().splitlines()
    keep = [r for r in rows[1:] if r.split(",")[0] in ("DJI_0072_dog_1.jpg", "DJI_0083_bus_4.jpg", "DJI_0050_person_1.jpg")]
    for row in keep:
        (root / row.split(",")[0]).symlink_to(frames / row.split(",")[0])
    (root / "boxes.csv").write_text("\n".join([rows[0], *keep]) + "\n")
    bench = build_stills(root, tmp_path / "out", preset="tiny", category_pattern=r"^DJI_\d+_([a-z]+)_\d+$")
    assert sorted(s.category for s in bench) == ["bus", "dog", "person"]
    for seq in bench:
        x, y, w, h = seq.gt[0]
        assert np.isfinite(seq.gt[0]).all() and w >= 4 and h >= 4
        frame = read_frame(seq.frames[0])
        assert frame.shape == (90, 160, 3) and frame.mean() < 80  # still night
