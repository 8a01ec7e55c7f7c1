"""Fig. 4 style qualitative strips: frames with each tracker's boxes, solid with an enhancer, dashed without."""

from __future__ import annotations

from collections.abc import Mapping, Sequence as Seq
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tae.data import Sequence


@dataclass(frozen=True)
class BoxTrack:
    """One method's per-frame boxes to draw: ``label`` in the legend, ``colour``, and ``dashed``."""

    label: str
    boxes: np.ndarray
    colour: str
    dashed: bool = False


def pick_frames(n_frames: int, count: int) -> list[int]:
    """``count`` frame indices spread evenly over a sequence, skipping frame 0 (the init box)."""
    if n_frames < 2:
        return [0]
    return sorted({int(round(v)) for v in np.linspace(1, n_frames - 1, num=min(count, n_frames - 1))})


def brighten_for_display(frame: np.ndarray, gamma: float) -> np.ndarray:
    """Display-only gamma so that night frames are visible in print; ``gamma=1`` shows them as recorded."""
    if gamma == 1.0:
        return frame
    return (255.0 * (frame.astype(np.float32) / 255.0) ** gamma).round().astype(np.uint8)


def qualitative_strip(
    rows: Seq[tuple[Sequence, Seq[BoxTrack]]],
    out_path: str | Path,
    frames_per_row: int = 4,
    display_gamma: float = 0.5,
    gt_colour: str = "#00ff00",
) -> Path:
    """Draw one row per sequence and ``frames_per_row`` frames, with the ground truth and every track.

    Writes PNG (and SVG when ``out_path`` ends in .svg); returns the written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    if not rows:
        raise ValueError("qualitative_strip needs at least one sequence")
    fig, axes = plt.subplots(len(rows), frames_per_row, figsize=(3.2 * frames_per_row, 2.0 * len(rows) + 0.6), squeeze=False)
    for r, (seq, tracks) in enumerate(rows):
        for c, index in enumerate(pick_frames(len(seq), frames_per_row)):
            ax = axes[r][c]
            ax.imshow(brighten_for_display(seq.frame(index), display_gamma))
            gt = seq.gt[index]
            if np.isfinite(gt).all():
                ax.add_patch(Rectangle(gt[:2], gt[2], gt[3], fill=False, edgecolor=gt_colour, linewidth=1.2))
            for track in tracks:
                b = track.boxes[index]
                if np.isfinite(b).all():
                    ax.add_patch(
                        Rectangle(b[:2], b[2], b[3], fill=False, edgecolor=track.colour, linewidth=1.4,
                                  linestyle="--" if track.dashed else "-")
                    )
            ax.text(4, 14, f"#{index + 1}", color="white", fontsize=8, weight="bold")
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(seq.name, fontsize=8)
        for c in range(len(pick_frames(len(seq), frames_per_row)), frames_per_row):
            axes[r][c].axis("off")
    handles = [Line2D([], [], color=gt_colour, label="ground truth")]
    seen: set[str] = set()
    for _, tracks in rows:
        for t in tracks:
            if t.label not in seen:
                seen.add(t.label)
                handles.append(Line2D([], [], color=t.colour, linestyle="--" if t.dashed else "-", label=t.label))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.stem}.tmp{out_path.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out_path)
    return out_path


def tracks_for(
    predictions: Mapping[str, np.ndarray], trackers: Seq[str], enhancer: str, baseline: str, colours: Seq[str],
    labels: Mapping[str, str] | None = None,
) -> list[BoxTrack]:
    """Tracks for one sequence: each tracker solid with ``enhancer`` and dashed with ``baseline``.

    ``predictions[f"{tracker}/{enhancer}"]`` holds the sequence's boxes; ``labels`` maps tracker
    and enhancer names to their display names.
    """
    labels = labels or {}
    out = []
    for tracker, colour in zip(trackers, colours):
        for name, dashed in ((enhancer, False), (baseline, True)):
            key = f"{tracker}/{name}"
            if key in predictions:
                label = labels.get(tracker, tracker) + (f" (+{labels.get(name, name)})" if not dashed else "")
                out.append(BoxTrack(label, np.asarray(predictions[key]), colour, dashed))
    return out
