"""``static``: the frame-1 box held on every frame — the tracker that does nothing.

It is the floor every tracking figure is read against: on a benchmark where targets move as they
do in real UAV footage it scores little (about 0.05 AUC on UAVDark135 against PrDiMP-50's
trajectories); where it scores as much as a tracker, the benchmark cannot tell that tracker from
standing still. It reads no frames, so it runs, and scores, the same with any enhancer and on any
rendering; the runner records no speed for it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from tae.trackers.base import Tracker, register


@register("static")
class StaticTracker(Tracker):
    """Returns the init box on every frame."""

    name = "static"
    reads_frames: ClassVar[bool] = False

    def __init__(self) -> None:
        super().__init__()
        self._box = np.full(4, np.nan)

    def _init(self, frame_rgb: np.ndarray | None, box: np.ndarray) -> None:
        self._box = box.copy()

    def _update(self, frame_rgb: np.ndarray | None) -> tuple[np.ndarray, bool]:
        return self._box.copy(), True
