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
* ``auto``: as ``onnxruntime``, but a size whose graph does not export, does not match, or is not
  faster than PyTorch in ``timing_passes`` interleaved passes of each (medians compared) stays on
  PyTorch. ``choices`` records what each size runs on; sessions and choices are kept for the
  process, so later sequences of a worker reuse them.

ONNX Runtime runs on the CPU with ``torch.get_num_threads()`` intra-op threads and no spinning
(waiting threads sleep, as ``tae.jobs.WAIT_POLICY`` makes torch's do). A CUDA device always uses
PyTorch (``onnxruntime`` with ``device=cuda`` is refused).
"""

from __future__ import annotations

import hashlib
import inspect
import statistics
import sys
import time
import warnings
from collections.abc import Callable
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
_CHOICES: dict[tuple[Any, ...], dict[tuple[int, int], str]] = {}
"""Per process, by fingerprint and settings: a worker that enhances sequence after sequence opens,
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
    from tae.models import export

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

    @property
    def sessions(self) -> dict[tuple[int, int], Any]:
        """This process's open sessions of this graph family, by (H, W)."""
        threads = self.threads or torch.get_num_threads()
        return _SESSIONS.setdefault((self.fingerprint, str(self.cache_dir), threads, self.spinning), {})

    def path(self, height: int, width: int) -> Path:
        """The cached graph for ``height`` x ``width``."""
        return self.cache_dir / f"{self.enhancer.name}-{self.fingerprint[:20]}-{height}x{width}.onnx"

    def _open(self, path: Path) -> Any:
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = self.threads or torch.get_num_threads()
        options.inter_op_num_threads = 1
        options.add_session_config_entry("session.intra_op.allow_spinning", "1" if self.spinning else "0")
        options.log_severity_level = 3  # no warnings about unused initialisers on every session
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])

    def session(self, height: int, width: int) -> Any:
        """The session for ``height`` x ``width`` (exporting the graph when the cache has none)."""
        key, sessions = (height, width), self.sessions
        if key not in sessions:
            from tae.models.export import export_onnx

            path = self.path(height, width)
            if not path.is_file():
                with warnings.catch_warnings():  # the tracer's notes on size-dependent constants: intended here
                    warnings.simplefilter("ignore")
                    export_onnx(self.enhancer, path, height, width, dynamic=True, opset=self.opset)
            sessions[key] = self._open(path)
        return sessions[key]

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        session = self.session(int(x.shape[-2]), int(x.shape[-1]))
        (y,) = session.run(["enhanced"], {"low": x.detach().cpu().contiguous().numpy().astype(np.float32, copy=False)})
        return torch.from_numpy(y)


def _seconds(fn: Callable[[], Any]) -> float:
    tic = time.perf_counter()
    fn()
    return time.perf_counter() - tic


class EnhancerRuntime:
    """``enhancer(x)`` through the chosen runtime (see the module docstring); call it like the enhancer."""

    def __init__(self, enhancer: Enhancer, runtime: Runtime = "torch", cache_dir: str | Path | None = None,
                 device: str = "cpu", tolerance: float = TOLERANCE, timing_passes: int = 5) -> None:
        check_runtime(runtime, device)
        if runtime != "torch" and cache_dir is None:
            raise ConfigError(f"runtime={runtime} needs a cache folder for its ONNX graphs (onnx_cache)")
        self.enhancer = enhancer
        self.name = enhancer.name
        on_cpu = torch.device(device).type == "cpu"
        self.runtime = runtime if on_cpu else "torch"
        self.tolerance = tolerance
        self.timing_passes = timing_passes
        self.onnx = OnnxSessions(enhancer, cache_dir) if self.runtime != "torch" else None
        self.choices: dict[tuple[int, int], str] = {} if self.onnx is None else _CHOICES.setdefault(
            (self.runtime, self.onnx.fingerprint, torch.get_num_threads(), tolerance), {})
        """The runtime each input size runs on (filled on first use of the size, shared in this
        process by runtimes of the same enhancer, runtime and thread count)."""

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        if self.onnx is None:
            return self.enhancer(x)
        key = (int(x.shape[-2]), int(x.shape[-1]))
        choice = self.choices.get(key)
        if choice is None:
            return self._first(x, key)
        return self.onnx(x) if choice == "onnxruntime" else self.enhancer(x)

    def _first(self, x: torch.Tensor, key: tuple[int, int]) -> torch.Tensor:
        """First batch of a size: export, check against PyTorch, and (``auto``) time both."""
        assert self.onnx is not None
        with torch.inference_mode():
            want = self.enhancer(x)
        try:
            got = self.onnx(x)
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
            self.choices[key] = "torch"
            return want
        if self.runtime == "auto":
            self.choices[key] = "onnxruntime" if self._onnx_faster(x) else "torch"
        else:
            self.choices[key] = "onnxruntime"
        return got if self.choices[key] == "onnxruntime" else want

    def _onnx_faster(self, x: torch.Tensor) -> bool:
        """Interleaved passes of both runtimes on ``x``: is ONNX Runtime's median time lower?"""
        assert self.onnx is not None
        torch_s, onnx_s = [], []
        with torch.inference_mode():
            for _ in range(self.timing_passes):
                torch_s.append(_seconds(lambda: self.enhancer(x)))
                onnx_s.append(_seconds(lambda: self.onnx(x)))
        return statistics.median(onnx_s) < statistics.median(torch_s)
