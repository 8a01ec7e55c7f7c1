"""The ``Tracker`` interface, its enhancer hooks, and the registry.

A tracker is initialised once with the first-frame box and then updated on every frame (OPE:
never re-initialised). Frames are RGB ``uint8 (H, W, 3)``; boxes are ``tae.boxes`` float
``[x, y, w, h]``. Conversion to whatever the wrapped code eats (BGR for OpenCV and pysot forks)
happens inside the subclass, at its edge.

Enhancer hooks (``set_enhancer(online_enhancer, where=...)``):

* ``"frame"``: every frame is enhanced before the tracker sees it (any tracker);
* ``"search_region"``: for whole-frame trackers, only the pysot-geometry search region around
  the previous box (the init box on frame 1) is enhanced, at the training crop's scale, and
  pasted back (``tae.enhancers.search_region.SearchRegionEnhancer``, which the caller passes);
* ``"crops"``: for crop-based trackers, the template crop at ``init`` and the search crop at
  every ``update`` are enhanced instead (the vision4robotics / SCT integration point). A
  subclass calls ``self.enhance_crop(crop, box, order)`` right after cropping and resizing,
  before any normalisation, on the float ``(1, 3, H, W)`` 0–255 tensor in the colour order it
  feeds the network (pysot-style: BGR; OSTrack-style: RGB); ``OnlineEnhancer.enhance_crops``
  does the reordering, /255, enhance, ×255 in one place (``channel_order="bgr"`` reproduces
  the harnesses that skipped the reordering). ``box`` is the target's ``[x, y, w, h]`` in crop
  pixels (template: the init box; search: the previous box mapped into the crop); it is kept
  in ``crop_box`` for enhancers and inspection. ``window`` (a ``tae.boxes.CropWindow``) says
  where the crop lies in the frame; with ``crop_diagnostics`` set (``tae.trackers.diagnostics``,
  the runner's ``track.diagnostics``) every enhanced crop is measured against the frame's
  ground truth mapped through it (``template`` crops in ``init``, ``search`` crops in ``update``).

Time spent inside the hooks during the last ``init``/``update`` is in ``enhance_seconds`` (and
the diagnostics' share in ``diagnostic_seconds``) so a runner can report tracker-alone and
tracker + enhancer speed from one run.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from tae.registry import registrar

if TYPE_CHECKING:  # no torch import for trackers that never see an enhancer
    from tae.boxes import CropWindow
    from tae.enhancers.online import OnlineEnhancer
    from tae.enhancers.search_region import SearchRegionEnhancer
    from tae.trackers.diagnostics import CropDiagnostics, CropKind

Hook = Literal["frame", "crops", "search_region"]

TRACKERS: dict[str, type[Tracker]] = {}
register = registrar(TRACKERS, "tracker")
"""Class decorator ``@register(name)`` registering a tracker for ``make_tracker``."""


class Tracker(ABC):
    """A single-object tracker under OPE; subclasses implement ``_init`` and ``_update``."""

    name: ClassVar[str] = "tracker"
    enhancer_hooks: ClassVar[tuple[Hook, ...]] = ("frame", "search_region")
    """Where an online enhancer can act on this tracker (``"crops"`` only for crop-based ones)."""
    deterministic: ClassVar[bool] = True
    """False where the wrapped code has randomness we cannot seed (same input, different boxes)."""
    reads_frames: ClassVar[bool] = True
    """False for trackers whose boxes do not depend on the frames (replayed result files, the static
    box): the runner then skips decoding frames and records no speed."""

    def __init__(self) -> None:
        self.frame_enhancer: OnlineEnhancer | None = None
        self.crop_enhancer: OnlineEnhancer | None = None
        self.region_enhancer: SearchRegionEnhancer | None = None
        self.previous_box: np.ndarray | None = None
        self.enhance_seconds = 0.0
        self.diagnostic_seconds = 0.0
        self.last_ok = True
        self.crop_box: np.ndarray | None = None
        """The target's box in the last crop passed to ``enhance_crop`` (crop pixels)."""
        self.crop_diagnostics: CropDiagnostics | None = None
        """Set by the runner to measure the enhanced crops (``tae.trackers.diagnostics``)."""
        self.crop_kind: CropKind = "template"
        self.report: dict[str, Any] = {}
        """Per-sequence facts worth recording (conventions detected, ...); reset by ``begin_sequence``."""

    @property
    def label(self) -> str:
        """The tracker's folder name in ``results/<benchmark>/<tracker>/<enhancer>/``."""
        return self.name

    def set_enhancer(self, enhancer: OnlineEnhancer | SearchRegionEnhancer | None, where: Hook = "frame") -> None:
        """Attach ``enhancer`` at the ``"frame"``, ``"crops"`` or ``"search_region"`` hook (the last
        takes a ``SearchRegionEnhancer``); ``None`` detaches all.

        The ``none`` enhancer detaches too (as ``tae.enhancers.online.is_identity`` makes the runner
        do): its /255, ×255 round trip on float crops is not bit-exact, and ``enhancer=none`` must
        give the boxes of no hook at all.
        """
        if enhancer is not None and where not in self.enhancer_hooks:
            raise ValueError(
                f"tracker {self.name!r} has no {where!r} enhancer hook (it offers: {', '.join(self.enhancer_hooks)})"
            )
        self.frame_enhancer = self.crop_enhancer = self.region_enhancer = None
        if enhancer is None or getattr(enhancer, "name", None) == "none":
            return
        if where == "search_region":
            from tae.enhancers.search_region import SearchRegionEnhancer

            if not isinstance(enhancer, SearchRegionEnhancer):
                raise TypeError(f"the search_region hook takes a SearchRegionEnhancer, got {type(enhancer).__name__}")
            self.region_enhancer = enhancer
        elif where == "frame":
            self.frame_enhancer = enhancer
        else:
            self.crop_enhancer = enhancer

    def begin_sequence(self, name: str, n_frames: int, frame_size: tuple[int, int] | None = None) -> None:
        """Called by the runner before ``init`` on each sequence (name, length and ``(width, height)``)."""
        self.report = {}

    def init(self, frame_rgb: np.ndarray, box: np.ndarray) -> np.ndarray:
        """Initialise on frame 1 with the ground-truth ``box``; returns the box recorded for frame 1."""
        self.enhance_seconds = self.diagnostic_seconds = 0.0
        self.crop_kind = "template"
        self.last_ok = True
        box = np.asarray(box, dtype=np.float64).reshape(4)
        self.previous_box = box
        self._init(self._enhanced_frame(frame_rgb), box)
        return self.first_box(box)

    def recorded_times(self) -> np.ndarray | None:
        """Per-frame seconds measured elsewhere (trackers replaying files); ``None``: time it here."""
        return None

    def first_box(self, init_box: np.ndarray) -> np.ndarray:
        """The frame-1 result line: the init box (trackers replaying files override this)."""
        return init_box.copy()

    def update(self, frame_rgb: np.ndarray) -> np.ndarray:
        """Track into the next frame; returns the float64 ``(4,)`` box (never missing)."""
        self.enhance_seconds = self.diagnostic_seconds = 0.0
        self.crop_kind = "search"
        box, ok = self._update(self._enhanced_frame(frame_rgb))
        self.last_ok = bool(ok)
        self.previous_box = np.asarray(box, dtype=np.float64).reshape(4)
        return self.previous_box.copy()

    def enhance_crop(self, crop: Any, box: np.ndarray | None = None, order: Literal["rgb", "bgr"] = "bgr",
                     window: CropWindow | None = None) -> Any:
        """The crop hook: a crop-based subclass passes each float 0–255 crop tensor here.

        ``order`` is the crop's colour order; ``box`` the target's box in crop pixels, if known;
        ``window`` where the crop lies in the frame (needed by ``crop_diagnostics``).
        """
        self.crop_box = None if box is None else np.asarray(box, dtype=np.float64).reshape(4)
        if self.crop_enhancer is None:
            return crop
        diagnostics = self.crop_diagnostics
        maps: dict[str, Any] | None = None if diagnostics is None else {}
        start = time.perf_counter()
        out = self.crop_enhancer.enhance_crops(crop, input_order=order, maps=maps)
        self.enhance_seconds += time.perf_counter() - start
        if diagnostics is not None:
            start = time.perf_counter()
            diagnostics.measure(self.crop_kind, crop, out, maps, window, self.crop_box)
            self.diagnostic_seconds += time.perf_counter() - start
        return out

    def _enhanced_frame(self, frame_rgb: np.ndarray) -> np.ndarray:
        if (self.frame_enhancer is None and self.region_enhancer is None) or not self.reads_frames:
            return frame_rgb
        start = time.perf_counter()
        if self.region_enhancer is not None:
            out = self.region_enhancer(frame_rgb, self.previous_box, input_order="rgb")
        else:
            out = self.frame_enhancer(frame_rgb, input_order="rgb")
        self.enhance_seconds += time.perf_counter() - start
        return out

    @abstractmethod
    def _init(self, frame_rgb: np.ndarray, box: np.ndarray) -> None:
        """Initialise on the (possibly enhanced) RGB frame."""

    @abstractmethod
    def _update(self, frame_rgb: np.ndarray) -> tuple[np.ndarray, bool]:
        """``(box, ok)`` on the (possibly enhanced) RGB frame; ``ok`` is recorded, not trusted."""


def make_tracker(name: str, **options: Any) -> Tracker:
    """Build the registered tracker ``name`` with ``options`` (the target of ``conf/tracker/*``)."""
    from tae.trackers import discover, find

    cls = find(name)
    if cls is None:
        raise KeyError(f"unknown tracker {name!r}; registered: {', '.join(sorted(discover()))}")
    return cls(**options)
