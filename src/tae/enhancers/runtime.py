"""Inference runtimes of an ``Enhancer``: PyTorch, or ONNX Runtime with one session per input size.

``EnhancerRuntime(enhancer, runtime)`` is called exactly like ``enhancer(x)``: a float32
``(B, 3, H, W)`` batch in [0, 1] in, the same shape clamped to [0, 1] out. The ONNX graph is the
enhancer's whole ``forward`` (padding to its multiple, the method, the crop back and the clamp),
traced for one H x W with a symbolic batch axis, so sizes and clamping are those of the torch
path by construction.

* ``torch``: ``enhancer(x)``.
* ``onnxruntime``: the graph of each new H x W is exported on first use into ``cache_dir`` as
  ``<enhancer>-<fingerprint>-<H>x<W>.onnx`` (written atomically, so concurrent workers can share
  the folder); the fingerprint covers the weights, the modules' settings, the source of the code
  that builds the graph and the torch/onnx versions, so a changed model never reuses a stale file.
  The first batch of each size is also run through PyTorch: a difference above ``tolerance`` is
  an error (:class:`RuntimeMismatch`).
* ``auto``: as ``onnxruntime``, but a size whose graph does not export or does not match stays
  on PyTorch, and one that does runs on whichever runtime is faster (below).

Both runtimes use ``threads`` intra-op threads (default ``torch.get_num_threads()``; ONNX Runtime
with no spinning: waiting threads sleep, as ``tae.jobs.WAIT_POLICY`` makes torch's do). With
``tune_threads`` a size also tries 1 thread. When a size has several candidates ``(runtime,
threads)``, its first batch times ``timing_passes`` interleaved passes of each and the lowest
median runs; every ``reprobe_every``-th later call runs another candidate once, so the choice
follows the machine's load (:class:`SizeChoice`). ``choices`` and ``thread_choices`` say what
each size runs on now, ``usage()`` how many passes each candidate ran; sessions and choices are
kept for the process, so later sequences of a worker reuse them. A CUDA device always uses
PyTorch with no tuning (``onnxruntime`` with ``device=cuda`` is refused).

Candidates compute the same function but not the same floating-point sums (oneDNN splits some
convolutions differently per thread count; ONNX Runtime has its own kernels): outputs differ by
~1e-7, which can move a uint8 value by one step. A fixed runtime and thread count give
run-to-run identical outputs.
"""

from __future__ import annotations

import hashlib
import inspect
import statistics
import sys
import time
import warnings
from collections import deque
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from tae.enhancers.base import Enhancer
from tae.errors import ConfigError, UserError

Runtime = Literal["torch", "onnxruntime", "auto"]
RUNTIMES: tuple[str, ...] = ("torch", "onnxruntime", "auto")
TOLERANCE = 1e-5
OPSET = 17

_SESSIONS: dict[tuple[Any, ...], dict[tuple[int, int], Any]] = {}
_CHOICES: dict[tuple[Any, ...], dict[tuple[int, int], SizeChoice]] = {}
"""Per process, by model and settings: a worker that enhances sequence after sequence opens,
checks and times each size once (the runners build a fresh ``OnlineEnhancer`` per sequence)."""


class RuntimeMismatch(UserError, RuntimeError):
    """ONNX Runtime's output differs from PyTorch's by more than the tolerance (or does not export)."""


def check_runtime(runtime: str, device: str = "cpu") -> None:
    """A :class:`ConfigError` for an unknown runtime, or ``onnxruntime`` on a non-CPU device."""
    if runtime not in RUNTIMES:
        raise ConfigError(f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}")
    if runtime == "onnxruntime" and torch.device(device).type != "cpu":
        raise ConfigError(f"runtime=onnxruntime runs on the CPU only, but device={device!r}; use runtime=torch or auto")


def _settings(module: torch.nn.Module) -> dict[str, Any]:
    """A module's plain settings (numbers, strings, tuples of them): what its ``forward`` reads
    besides the tensors, e.g. a curve fusion mode or a padding multiple."""
    plain = (bool, int, float, str, type(None))
    return {k: v for k, v in vars(module).items()
            if not k.startswith("_") and k != "training"
            and (isinstance(v, plain) or (isinstance(v, tuple) and all(isinstance(i, plain) for i in v)))}


def _source_files(enhancer: Enhancer) -> list[Path]:
    """The files defining the classes of ``enhancer``'s modules (and the export code)."""
    files = {Path(inspect.getfile(Enhancer))}
    for module in enhancer.modules():
        for cls in type(module).__mro__:
            if cls.__module__.startswith("tae."):
                files.add(Path(inspect.getfile(cls)))
    from tae.enhancers import export

    files.add(Path(inspect.getfile(export)))
    return sorted(files)


def enhancer_fingerprint(enhancer: Enhancer, opset: int = OPSET) -> str:
    """A digest of everything the exported graph depends on: class, weights and buffers, every
    module's plain settings, the source files of its classes, torch, onnx and the opset."""
    import onnx

    digest = hashlib.sha256()
    digest.update(f"{type(enhancer).__module__}.{type(enhancer).__qualname__}\0{torch.__version__}\0"
                  f"{onnx.__version__}\0{opset}\n".encode())
    for name, tensor in enhancer.state_dict().items():
        t = tensor.detach().cpu().contiguous()
        digest.update(f"{name}\0{t.dtype}\0{tuple(t.shape)}\n".encode())
        digest.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    for name, module in enhancer.named_modules():
        digest.update(f"{name}\0{type(module).__qualname__}\0{sorted(_settings(module).items())!r}\n".encode())
    for path in _source_files(enhancer):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


class OnnxSessions:
    """ONNX Runtime sessions of one enhancer, one per input H x W, exported on first use into ``cache_dir``."""

    def __init__(self, enhancer: Enhancer, cache_dir: str | Path, threads: int | None = None, opset: int = OPSET,
                 spinning: bool = False) -> None:
        self.enhancer = enhancer.eval()
        self.cache_dir = Path(cache_dir)
        self.threads = threads
        self.spinning = spinning
        """ORT's idle intra-op threads spin (its default) instead of sleeping; off: see the module docstring."""
        self.opset = opset
        self.fingerprint = enhancer_fingerprint(enhancer, opset)

    def intra_op_threads(self, threads: int | None = None) -> int:
        """``threads``, else the sessions' ``threads``, else ``torch.get_num_threads()``."""
        return int(threads or self.threads or torch.get_num_threads())

    def sessions(self, threads: int | None = None) -> dict[tuple[int, int], Any]:
        """This process's open sessions of this graph family with ``threads`` intra-op threads, by (H, W)."""
        return _SESSIONS.setdefault((self.fingerprint, str(self.cache_dir), self.intra_op_threads(threads),
                                     self.spinning), {})

    def path(self, height: int, width: int) -> Path:
        """The cached graph for ``height`` x ``width``."""
        return self.cache_dir / f"{self.enhancer.name}-{self.fingerprint[:20]}-{height}x{width}.onnx"

    def _open(self, path: Path, threads: int) -> Any:
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.add_session_config_entry("session.intra_op.allow_spinning", "1" if self.spinning else "0")
        options.log_severity_level = 3  # no warnings about unused initialisers on every session
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])

    def session(self, height: int, width: int, threads: int | None = None) -> Any:
        """The session for ``height`` x ``width`` (exporting the graph when the cache has none)."""
        threads = self.intra_op_threads(threads)
        key, sessions = (height, width), self.sessions(threads)
        if key not in sessions:
            from tae.enhancers.export import export_onnx

            path = self.path(height, width)
            if not path.is_file():
                with warnings.catch_warnings():  # the tracer's notes on size-dependent constants: intended here
                    warnings.simplefilter("ignore")
                    export_onnx(self.enhancer, path, height, width, dynamic=True, opset=self.opset)
            sessions[key] = self._open(path, threads)
        return sessions[key]

    def __call__(self, x: torch.Tensor, threads: int | None = None) -> torch.Tensor:
        """``x`` through the session of its size with ``threads`` intra-op threads (default: the
        sessions' ``threads``, else ``torch.get_num_threads()``)."""
        session = self.session(int(x.shape[-2]), int(x.shape[-1]), threads)
        (y,) = session.run(["enhanced"], {"low": x.detach().cpu().contiguous().numpy().astype(np.float32, copy=False)})
        return torch.from_numpy(y)


class SizeChoice:
    """The candidates ``(runtime, threads)`` of one input size, their latest times, and the one that runs.

    Each candidate keeps its last ``window`` times; the one with the lowest median runs. Every
    ``reprobe_every``-th call runs one of the others instead (in turn), so a choice made at one
    load follows the load when it changes: a candidate that has become faster wins within a few
    probes, and a probe of a slower one costs at most one pass in ``reprobe_every``.
    """

    def __init__(self, candidates: list[tuple[str, int]], window: int, reprobe_every: int) -> None:
        self.times: dict[tuple[str, int], deque[float]] = {c: deque(maxlen=window) for c in candidates}
        self.reprobe_every = reprobe_every
        self.calls: dict[tuple[str, int], int] = dict.fromkeys(candidates, 0)
        self.chosen = candidates[0]
        self._probes = 0

    def next(self) -> tuple[str, int]:
        """The candidate to run now."""
        done = sum(self.calls.values())
        others = [c for c in self.times if c != self.chosen]
        if others and done % self.reprobe_every == self.reprobe_every - 1:
            self._probes += 1
            return others[(self._probes - 1) % len(others)]
        return self.chosen

    def record(self, candidate: tuple[str, int], seconds: float) -> None:
        """One pass of ``candidate`` took ``seconds``; the fastest median now runs."""
        self.times[candidate].append(seconds)
        self.calls[candidate] += 1
        timed = {c: statistics.median(t) for c, t in self.times.items() if t}
        self.chosen = min(timed, key=lambda c: (timed[c], c != self.chosen))


class EnhancerRuntime:
    """``enhancer(x)`` through the chosen runtime and thread count (see the module docstring); call
    it like the enhancer.

    ``threads`` is the intra-op thread count (default ``torch.get_num_threads()``). With
    ``tune_threads`` and more than 1 thread on the CPU, each input size also tries 1 thread and
    keeps whichever is faster (:class:`SizeChoice`): many small ops pay a thread wake-up each,
    so on a small input, or beside another busy process, 1 thread can beat 2 (``docs/reference/runtimes.md``).
    """

    def __init__(self, enhancer: Enhancer, runtime: Runtime = "torch", cache_dir: str | Path | None = None,
                 device: str = "cpu", tolerance: float = TOLERANCE, timing_passes: int = 5,
                 threads: int | None = None, tune_threads: bool = False, reprobe_every: int = 32) -> None:
        check_runtime(runtime, device)
        if runtime != "torch" and cache_dir is None:
            raise ConfigError(f"runtime={runtime} needs a cache folder for its ONNX graphs (onnx_cache)")
        if timing_passes < 1 or reprobe_every < 2:
            raise ConfigError(f"timing_passes must be >= 1 and reprobe_every >= 2, got {timing_passes}, {reprobe_every}")
        self.enhancer = enhancer
        self.name = enhancer.name
        on_cpu = torch.device(device).type == "cpu"
        self.runtime = runtime if on_cpu else "torch"
        self.tolerance = tolerance
        self.timing_passes = timing_passes
        self.reprobe_every = reprobe_every
        self.threads = int(threads or torch.get_num_threads())
        self.thread_counts = (self.threads, 1) if tune_threads and on_cpu and self.threads > 1 else (self.threads,)
        self.onnx = OnnxSessions(enhancer, cache_dir) if self.runtime != "torch" else None
        key = _settings_key(enhancer) if self.onnx is None else self.onnx.fingerprint
        self.sizes: dict[tuple[int, int], SizeChoice] = _CHOICES.setdefault(
            (self.runtime, key, self.thread_counts, tolerance, timing_passes, reprobe_every), {})
        """Each input size's candidates and choice (made on first use of the size, shared in this
        process by runtimes of the same enhancer, runtime and thread counts)."""

    @property
    def choices(self) -> dict[tuple[int, int], str]:
        """The runtime each input size runs on now."""
        return {size: choice.chosen[0] for size, choice in self.sizes.items()}

    @property
    def thread_choices(self) -> dict[tuple[int, int], int]:
        """The intra-op thread count each input size runs with now."""
        return {size: choice.chosen[1] for size, choice in self.sizes.items()}

    def usage(self) -> dict[str, dict[str, int]]:
        """Passes run so far per size (``HxW``) and candidate (``runtime/threads``), probes included."""
        return {f"{h}x{w}": {f"{r}/{n}": calls for (r, n), calls in choice.calls.items() if calls}
                for (h, w), choice in self.sizes.items()}

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        key = (int(x.shape[-2]), int(x.shape[-1]))
        choice = self.sizes.get(key)
        if choice is None:
            return self._first(x, key)
        if len(choice.times) == 1:
            choice.calls[choice.chosen] += 1
            return self._run(choice.chosen, x)
        candidate = choice.next()
        tic = time.perf_counter()
        y = self._run(candidate, x)
        choice.record(candidate, time.perf_counter() - tic)
        return y

    def _run(self, candidate: tuple[str, int], x: torch.Tensor) -> torch.Tensor:
        runtime, threads = candidate
        if runtime == "onnxruntime":
            assert self.onnx is not None
            return self.onnx(x, threads)
        if threads == torch.get_num_threads():
            return self.enhancer(x)
        before = torch.get_num_threads()
        torch.set_num_threads(threads)
        try:
            return self.enhancer(x)
        finally:
            torch.set_num_threads(before)

    def _first(self, x: torch.Tensor, key: tuple[int, int]) -> torch.Tensor:
        """First batch of a size: export and check against PyTorch (ONNX Runtime), then time the
        candidates in interleaved passes when there are several."""
        with torch.inference_mode():
            if self.onnx is None:
                runtimes, y = ["torch"], self._run(("torch", self.threads), x)
            else:
                runtimes, y = self._check_onnx(x, key)
            candidates = [(r, n) for r in runtimes for n in self.thread_counts]
            choice = SizeChoice(candidates, self.timing_passes, self.reprobe_every)
            choice.calls[candidates[0]] += 1  # y is its output
            if len(candidates) > 1:
                for _ in range(self.timing_passes):
                    for candidate in candidates:
                        tic = time.perf_counter()
                        self._run(candidate, x)
                        choice.record(candidate, time.perf_counter() - tic)
        self.sizes[key] = choice
        return y

    def _check_onnx(self, x: torch.Tensor, key: tuple[int, int]) -> tuple[list[str], torch.Tensor]:
        """The runtimes size ``key`` may run on, and the first one's output for ``x``: ONNX Runtime
        when its graph exports and agrees with PyTorch within the tolerance (an error under
        ``onnxruntime``), and PyTorch under ``auto``."""
        assert self.onnx is not None
        want = self._run(("torch", self.threads), x)
        try:
            got = self._run(("onnxruntime", self.threads), x)
            error = float((got - want).abs().max())
            if error > self.tolerance or got.shape != want.shape:
                raise RuntimeMismatch(f"enhancer {self.name!r} at {key[0]}x{key[1]}: ONNX Runtime differs from PyTorch "
                                      f"by {error:.3g} > {self.tolerance:g} (graph {self.onnx.path(*key)})")
        except Exception as err:
            if self.runtime == "onnxruntime":
                if isinstance(err, RuntimeMismatch):
                    raise
                raise RuntimeMismatch(f"enhancer {self.name!r} does not run through ONNX Runtime at {key[0]}x{key[1]} "
                                      f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}); "
                                      "use runtime=torch") from None
            print(f"tae: {self.name} at {key[0]}x{key[1]} stays on PyTorch ({str(err).splitlines()[0]})", file=sys.stderr)
            return ["torch"], want
        return (["onnxruntime", "torch"] if self.runtime == "auto" else ["onnxruntime"]), got


def _settings_key(enhancer: Enhancer) -> tuple[Any, ...]:
    """What an enhancer's speed depends on (its classes and settings, not its weights): the key
    that lets the next sequence's copy of the same model reuse the choices made for it."""
    return tuple((name, type(m).__qualname__, repr(sorted(_settings(m).items()))) for name, m in enhancer.named_modules())
