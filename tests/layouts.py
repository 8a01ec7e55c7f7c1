"""Builders of tiny benchmark trees in each published layout (shared by the reader and prepare tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tae.data import write_frame

SIZE = (16, 12)  # (width, height) of every fixture frame


def frames(folder: Path, count: int, digits: int = 5, ext: str = ".jpg", start: int = 1, size=SIZE) -> list[Path]:
    """``count`` tiny frames named ``{start:0{digits}d}{ext}`` ... in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        path = folder / f"{start + i:0{digits}d}{ext}"
        write_frame(path, np.full((size[1], size[0], 3), 10 * i % 256, np.uint8))
        paths.append(path)
    return paths


def boxes(count: int, offset: float = 0.0) -> np.ndarray:
    """``count`` distinct boxes inside a SIZE frame."""
    i = np.arange(count, dtype=float)
    return np.stack([1 + i % 5 + offset, 2 + i % 3, 4 + i % 2, 5 + np.zeros(count)], axis=1)


def annotation(path: Path, rows: np.ndarray, sep: str = ",", trailing: str = "\n") -> Path:
    """Write ``rows`` one per line (``nan`` rows as ``NaN``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(sep.join("NaN" if np.isnan(v) else f"{v:g}" for v in row) for row in rows)
    path.write_text(text + trailing)
    return path


def attributes(path: Path, flags: list[int], sep: str = ",") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(sep.join(str(f) for f in flags) + "\n")
    return path


def uavdark135(root: Path, variant: str = "A", nest: bool = True, with_att: bool = True) -> Path:
    """Variant A: Sequences/ + anno_revise/; B: data_seq/ + anno/; optionally under UAVDark135_TSP_out/."""
    base = root / "UAVDark135_TSP_out" if nest else root
    img, anno = ("Sequences", "anno_revise") if variant == "A" else ("data_seq", "anno")
    for k, (seq, n) in enumerate([("car1", 4), ("person3_1", 3)]):
        frames(base / img / seq, n, digits=5)
        annotation(base / anno / f"{seq}.txt", boxes(n, k))
        if with_att:
            attributes(base / "att" / f"{seq}.txt", [1, 0, k, 0, 1])
    return root


def darktrack2021(root: Path) -> Path:
    """data_seq/ + anno/, 6-digit frames; ``person_9`` has more boxes than frames (as published)."""
    base = root / "DarkTrack2021"
    frames(base / "data_seq" / "car_1", 12, digits=6)
    annotation(base / "anno" / "car_1.txt", boxes(12), sep=" ")
    frames(base / "data_seq" / "person_9", 3, digits=6)
    annotation(base / "anno" / "person_9.txt", boxes(5), sep="\t")
    return root


def nat2021(root: Path) -> Path:
    """NAT2021_test/{NAT2021,NAT2021L}/{data_seq,anno,att}."""
    for part, seqs in (("NAT2021", ["N01001", "N02001"]), ("NAT2021L", ["N04001"])):
        base = root / "NAT2021_test" / part
        for k, seq in enumerate(seqs):
            frames(base / "data_seq" / seq, 3 + k, digits=6)
            annotation(base / "anno" / f"{seq}.txt", boxes(3 + k))
            flags = [0] * 12
            flags[6] = 1  # LAI
            flags[k] = 1
            attributes(base / "att" / f"{seq}.txt", flags)
    return root


def sequence_folders(root: Path) -> Path:
    """OTB/UAV123 style: <seq>/img/ + groundtruth_rect.txt (tab) or groundtruth.txt (comma)."""
    frames(root / "Basketball" / "img", 3, digits=4)
    annotation(root / "Basketball" / "groundtruth_rect.txt", boxes(3), sep="\t")
    frames(root / "bike1" / "img", 2, digits=6)
    annotation(root / "bike1" / "groundtruth.txt", boxes(2))
    return root


def darksot(root: Path) -> Path:
    """A guessed DarkSOT layout: DarkSOT_{Train,Test}/<seq>/img + <seq>.txt, a class map, attribute files."""
    names = {"Train": ["car_001", "people_002"], "Test": ["van_003"]}
    for split, seqs in names.items():
        for k, seq in enumerate(seqs):
            folder = root / f"DarkSOT_{split}" / seq
            frames(folder / "img", 3, digits=4, ext=".png")
            annotation(folder / f"{seq}.txt", boxes(3, k))
            attributes(root / "att" / f"{seq}.txt", [1] * 6 + [0] * 6, sep=" ")
    (root / "classes.txt").write_text("car_001,Car\npeople_002,Pedestrian\nvan_003,van\n")
    return root


def got10k(root: Path, n_train: int = 3, n_frames: int = 5, absent: int = 2) -> Path:
    """GOT-10k's layout: train/list.txt and GOT-10k_Train_NNNNNN folders (8-digit frames, groundtruth,
    absence and cover labels), frame ``absent`` of the first sequence out of view."""
    names = [f"GOT-10k_Train_{i + 1:06d}" for i in range(n_train)]
    for i, name in enumerate(names):
        folder = root / "train" / name
        frames(folder, n_frames, digits=8)
        annotation(folder / "groundtruth.txt", boxes(n_frames, offset=i))
        (folder / "absence.label").write_text("".join(f"{int(i == 0 and t == absent)}\n" for t in range(n_frames)))
        (folder / "cover.label").write_text("".join(f"{0 if i == 0 and t == absent else 8}\n" for t in range(n_frames)))
    (root / "train" / "list.txt").write_text("\n".join(names) + "\n")
    return root
