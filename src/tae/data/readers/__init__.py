"""Benchmark readers: one registry from a format name to a reader returning a ``Benchmark``.

``read_benchmark("uavdark135", root="/data/UAVDark135")`` reads a benchmark; every reader takes
``root`` plus its own options as keyword arguments (the keys of ``conf/dataset/<name>.yaml`` other
than ``name``, ``format`` and ``root``). A registry value may be the string ``"module:function"``,
imported only when that format is asked for (NightSynth's generator is heavy).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from typing import Any

from tae.data.readers.common import (
    Annotation,
    FrameCheck,
    ReadReport,
    check_benchmark_frames,
    collect_report,
    data_warning,
    lenient_reading,
    read_annotation,
    read_attribute_file,
)
from tae.data.readers.darksot import DARKSOT_ATTRIBUTES, DARKSOT_CLASSES, PUBLISHED_COUNTS, read_darksot
from tae.data.readers.got10k import read_got10k
from tae.data.readers.layout import (
    NAT2021_ATTRIBUTES,
    UAV123_ATTRIBUTES,
    UAVDARK135_ATTRIBUTES,
    read_darktrack2021,
    read_layout,
    read_nat2021,
    read_nat2021l,
    read_probed,
    read_sequence_folders,
    read_uavdark135,
)
from tae.data.readers.pysot_json import read_pysot_json, write_pysot_json
from tae.data.sequence import Benchmark
from tae.errors import ConfigError

READERS: dict[str, Callable[..., Benchmark] | str] = {
    "uavdark135": read_uavdark135,
    "darktrack2021": read_darktrack2021,
    "nat2021": read_nat2021,
    "nat2021l": read_nat2021l,
    "sequence_folders": read_sequence_folders,
    "pysot_json": read_pysot_json,
    "darksot": read_darksot,
    "got10k": read_got10k,
    "layout": read_layout,
    "nightsynth": "tae.data.nightsynth:build_benchmark",
    "stills": "tae.data.stills:build_stills",
}


def get_reader(format: str) -> Callable[..., Benchmark]:
    """The reader callable registered for ``format`` (importing a lazy ``module:function`` entry)."""
    if format not in READERS:
        raise ConfigError(f"unknown dataset format {format!r}; known: {', '.join(sorted(READERS))}")
    reader = READERS[format]
    if isinstance(reader, str):
        module, _, attr = reader.partition(":")
        reader = getattr(importlib.import_module(module), attr)
    return reader


def _named_options(function: Callable[..., Any]) -> tuple[set[str], bool]:
    parameters = inspect.signature(function).parameters.values()
    names = {p.name for p in parameters if p.kind is not inspect.Parameter.VAR_KEYWORD}
    return names, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)


def reader_options(reader: Callable[..., Any]) -> set[str] | None:
    """The keyword options ``reader`` takes; None for a reader that checks its own (NightSynth).
    The layout readers pass what they do not name on to ``read_probed`` and ``read_layout``."""
    names, more = _named_options(reader)
    if not more:
        return names
    if reader.__module__.startswith(__name__):
        return names | _named_options(read_probed)[0] | _named_options(read_layout)[0]
    return None


READING_OPTIONS = ("lenient", "verify_frames")
"""Options every format takes (``read_benchmark``'s own, not the reader's)."""


def read_benchmark(format: str, *, lenient: bool = False, verify_frames: FrameCheck = "header",
                   **options: Any) -> Benchmark:
    """Read a benchmark with the reader registered for ``format``; ``options`` include ``root``.

    ``lenient`` reads box rows of a negative size (or NaN in some fields only) as no box, named in
    a warning, instead of failing on them (``lenient_reading``: for LaSOT and GOT-10k train, whose
    published annotations hold such rows); ``verify_frames`` says how every frame is checked
    (``header`` or ``decode``, see ``check_benchmark_frames``). An option the reader does not take is a
    :class:`~tae.errors.ConfigError` listing those it takes."""
    reader = get_reader(format)
    accepted = reader_options(reader)
    unknown = sorted(set(options) - accepted) if accepted is not None else []
    if unknown:
        raise ConfigError(f"dataset format {format!r} has no option {', '.join(map(repr, unknown))} "
                          f"(its options: {', '.join(sorted((accepted - {'root'}) | set(READING_OPTIONS)))})")
    if verify_frames not in ("header", "decode"):
        raise ConfigError(f"dataset.verify_frames={verify_frames}: expected header (every frame whole and of its "
                          "sequence's size, from its header and end) or decode (and decoded in full)")
    with lenient_reading(bool(lenient)):
        benchmark = reader(**options)
    check_benchmark_frames(benchmark, verify_frames)
    return benchmark


__all__ = [
    "Annotation",
    "DARKSOT_ATTRIBUTES",
    "DARKSOT_CLASSES",
    "NAT2021_ATTRIBUTES",
    "PUBLISHED_COUNTS",
    "READERS",
    "ReadReport",
    "UAV123_ATTRIBUTES",
    "UAVDARK135_ATTRIBUTES",
    "check_benchmark_frames",
    "collect_report",
    "data_warning",
    "get_reader",
    "lenient_reading",
    "read_annotation",
    "read_attribute_file",
    "read_benchmark",
    "read_darksot",
    "read_got10k",
    "read_darktrack2021",
    "read_layout",
    "read_nat2021",
    "read_nat2021l",
    "read_probed",
    "read_pysot_json",
    "read_sequence_folders",
    "read_uavdark135",
    "write_pysot_json",
]
