"""Sequences, benchmarks, index files and frame I/O."""

from tae.data.frames import image_size, list_frames, read_frame, write_frame
from tae.data.index import load_index, safe_join, write_index, write_json_atomic, write_lines_atomic
from tae.data.sequence import Benchmark, Sequence

__all__ = [
    "Benchmark",
    "Sequence",
    "image_size",
    "list_frames",
    "load_index",
    "read_frame",
    "safe_join",
    "write_frame",
    "write_index",
    "write_json_atomic",
    "write_lines_atomic",
]
