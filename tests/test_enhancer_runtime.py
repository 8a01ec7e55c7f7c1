"""ONNX Runtime inference of any enhancer: parity with PyTorch, the graph cache, `auto`, the config keys."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from tae.enhancers import load_enhancer
from tae.enhancers.base import Enhancer
from tae.enhancers import runtime as runtime_module
from tae.enhancers.online import OnlineEnhancer
from tae.enhancers.runtime import EnhancerRuntime, OnnxSessions, RuntimeMismatch, SizeChoice, enhancer_fingerprint
from tae.errors import ConfigError

torch.set_num_threads(1)
SIZES = [(37, 53), (64, 64), (48, 80)]  # 37x53: no side a multiple of any enhancer's padding


@pytest.fixture(autouse=True)
def fresh_process_caches(monkeypatch):
    """Each test starts as a fresh worker: no open sessions, no choices made."""
    monkeypatch.setattr(runtime_module, "_SESSIONS", {})
    monkeypatch.setattr(runtime_module, "_CHOICES", {})


def _perturbed(name: str) -> Enhancer:
    """``name`` with its weights moved off the init (a uniform GPP or identity curves would hide errors)."""
    torch.manual_seed(3)
    model = load_enhancer(name)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return model


@pytest.mark.parametrize("name", ["tae", "zero_dce_pp"])
def test_onnxruntime_matches_pytorch_on_every_size(tmp_path, name):
    model = _perturbed(name)
    runtime = EnhancerRuntime(model, "onnxruntime", tmp_path)
    for h, w in SIZES:
        for batch in (2, 1):  # the batch axis is symbolic: one graph serves both
            x = torch.rand(batch, 3, h, w, generator=torch.Generator().manual_seed(h + batch)) * 0.4
            with torch.inference_mode():
                got, want = runtime(x), model(x)
            assert got.shape == want.shape == x.shape
            assert float((got - want).abs().max()) <= 1e-5
            assert got.min() >= 0.0 and got.max() <= 1.0
    assert runtime.choices == {size: "onnxruntime" for size in SIZES}
    assert sorted(p.name for p in tmp_path.glob("*.onnx")) == sorted(runtime.onnx.path(*s).name for s in SIZES)
    assert not list(tmp_path.glob(".*"))  # no temp files left


def test_online_enhancer_frames_and_crops_agree_across_runtimes(tmp_path):
    model = _perturbed("tae")
    torch_path = OnlineEnhancer(model)
    onnx_path = OnlineEnhancer(model, runtime="onnxruntime", onnx_cache=tmp_path)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 90, (45, 61, 3), dtype=np.uint8) for _ in range(2)]
    for a, b in zip(torch_path.enhance_images(frames), onnx_path.enhance_images(frames)):
        assert a.dtype == b.dtype == np.uint8 and np.abs(a.astype(int) - b.astype(int)).max() <= 1
    crops = torch.from_numpy(rng.uniform(0, 80, (1, 3, 31, 31)).astype(np.float32))
    diff = onnx_path.enhance_crops(crops) - torch_path.enhance_crops(crops)
    assert float(diff.abs().max()) <= 255 * 1e-5


def test_the_cache_is_reused_and_keyed_by_weights_and_settings(tmp_path, monkeypatch):
    model = _perturbed("zero_dce_pp")
    x = torch.rand(1, 3, 40, 40) * 0.3
    first = EnhancerRuntime(model, "onnxruntime", tmp_path)
    first(x)
    (graph,) = tmp_path.glob("*.onnx")

    def no_export(*args, **kwargs):
        raise AssertionError("the cached graph should have been reused")

    monkeypatch.setattr("tae.enhancers.export.export_onnx", no_export)
    monkeypatch.setattr(runtime_module, "_SESSIONS", {})  # a new worker: only the file is left
    monkeypatch.setattr(runtime_module, "_CHOICES", {})
    again = EnhancerRuntime(model, "onnxruntime", tmp_path)
    with torch.inference_mode():
        assert float((again(x) - model(x)).abs().max()) <= 1e-5 and again.onnx.path(40, 40) == graph

    fingerprint = enhancer_fingerprint(model)
    other_weights = load_enhancer("zero_dce_pp")
    other_setting = _perturbed("zero_dce_pp")
    other_setting.scale_factor = 6  # a plain attribute forward reads, not a tensor
    assert len({fingerprint, enhancer_fingerprint(other_weights), enhancer_fingerprint(other_setting)}) == 3
    assert enhancer_fingerprint(_perturbed("zero_dce_pp")) == fingerprint


class _Traced(Enhancer):
    """Multiplies by the input's mean as a Python float: the trace freezes it, so ONNX is wrong elsewhere."""

    name = "traced"

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        return x * float(x.mean()) * 2


def test_a_worker_checks_and_times_each_size_once(tmp_path, monkeypatch):
    model = _perturbed("zero_dce_pp")
    x = torch.rand(1, 3, 24, 24) * 0.3
    first = EnhancerRuntime(model, "auto", tmp_path)
    first(x)

    def no_second_look(*args, **kwargs):
        raise AssertionError("the size was already checked and timed in this process")

    monkeypatch.setattr(EnhancerRuntime, "_first", no_second_look)
    later = EnhancerRuntime(model, "auto", tmp_path)  # the next sequence's OnlineEnhancer
    with torch.inference_mode():
        assert float((later(x) - model(x)).abs().max()) <= 1e-5 and later.choices == first.choices


def test_a_graph_that_differs_is_an_error_or_stays_on_torch(tmp_path):
    x = torch.full((1, 3, 8, 8), 0.1)
    with pytest.raises(RuntimeMismatch, match=r"traced.*8x8.*differs from PyTorch"):
        EnhancerRuntime(_Traced(), "onnxruntime", tmp_path)(x)
    auto = EnhancerRuntime(_Traced(), "auto", tmp_path)
    assert torch.equal(auto(x), _Traced()(x)) and auto.choices == {(8, 8): "torch"}


def test_an_enhancer_without_a_graph_stays_on_torch_under_auto(tmp_path):
    clahe = load_enhancer("clahe")  # OpenCV inside: no ONNX graph reproduces it
    x = torch.rand(1, 3, 24, 24)
    auto = EnhancerRuntime(clahe, "auto", tmp_path)
    assert torch.equal(auto(x), clahe(x)) and auto.choices == {(24, 24): "torch"}


class _SlowTorch(Enhancer):
    """Python-side sleep in ``enhance``: PyTorch pays it on every call, the traced graph never."""

    name = "slow_torch"

    def __init__(self) -> None:
        super().__init__()
        self.gain = torch.nn.Parameter(torch.tensor(1.5))

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        time.sleep(0.01)
        return x * self.gain


def test_auto_takes_onnxruntime_only_where_it_is_faster(tmp_path, monkeypatch):
    x = torch.rand(1, 3, 16, 16) * 0.5
    fast = EnhancerRuntime(_SlowTorch(), "auto", tmp_path, timing_passes=3)
    fast(x)
    assert fast.choices == {(16, 16): "onnxruntime"}

    run_session = OnnxSessions.__call__

    def slow_session(self, batch, threads=None):
        time.sleep(0.05)
        return run_session(self, batch, threads)

    monkeypatch.setattr(OnnxSessions, "__call__", slow_session)
    monkeypatch.setattr(runtime_module, "_CHOICES", {})
    slow = EnhancerRuntime(_SlowTorch(), "auto", tmp_path, timing_passes=3)
    slow(x)
    assert slow.choices == {(16, 16): "torch"}


def test_bad_runtime_settings_fail_in_one_line(tmp_path):
    model = load_enhancer("zero_dce_pp")
    with pytest.raises(ConfigError, match="runtime must be one of torch, onnxruntime, auto"):
        EnhancerRuntime(model, "tensorrt", tmp_path)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="CPU only"):
        EnhancerRuntime(model, "onnxruntime", tmp_path, device="cuda")
    with pytest.raises(ConfigError, match="cache folder"):
        EnhancerRuntime(model, "auto", None)
    assert EnhancerRuntime(model, "auto", tmp_path, device="cuda").runtime == "torch"  # auto: torch on a GPU


def test_enhance_and_track_stages_select_the_runtime(tmp_path):
    from tae.data import read_frame
    from tae.stages import enhance, track
    from tae.stages.config import compose
    from tiny_benchmark import make_tiny_benchmark

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    weights = tmp_path / "zdce.pth"
    torch.save(_perturbed("zero_dce_pp").state_dict(), weights)
    common = ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
              f"paths.results={tmp_path / 'results'}", f"paths.models={tmp_path / 'models'}", "enhance.isolate=false",
              "track.isolate=false", "enhance.mlflow=false", "track.mlflow=false", "enhancer=zero_dce_pp",
              f"enhancer.weights={weights}"]
    enhance.run(compose([*common, "enhance.label=zdce_torch"]))
    enhance.run(compose([*common, "enhance.label=zdce_ort", "enhance.runtime=onnxruntime"]))
    root = tmp_path / "data" / "enhanced" / "tiny"
    assert (tmp_path / "models" / "onnx_cache").is_dir() and list((tmp_path / "models" / "onnx_cache").glob("*.onnx"))
    assert '"runtime": "onnxruntime"' in (root / "zdce_ort" / "enhancer.json").read_text()
    assert '"runtime"' not in (root / "zdce_torch" / "enhancer.json").read_text()
    for frame in sorted((root / "zdce_torch" / "seq0").glob("*.png")):
        a, b = read_frame(frame).astype(int), read_frame(root / "zdce_ort" / "seq0" / frame.name).astype(int)
        assert np.abs(a - b).max() <= 1
    outcome = track.run(compose([*common, "tracker=kcf", "track.mode=online", "track.runtime=auto"]))
    assert not outcome.failures and outcome.summary["runtime"] == "auto"


def test_a_size_choice_runs_the_fastest_median_and_follows_a_change_of_load():
    choice = SizeChoice([("torch", 2), ("torch", 1)], window=3, reprobe_every=4)
    for _ in range(3):
        choice.record(("torch", 2), 0.020)
        choice.record(("torch", 1), 0.010)
    assert choice.chosen == ("torch", 1)
    ran = []
    for _ in range(40):  # 2 threads drop from 20 to 5 ms, below 1 thread's 10 (the other process stopped)
        candidate = choice.next()
        ran.append(candidate)
        choice.record(candidate, 0.005 if candidate == ("torch", 2) else 0.010)
    two = [i for i, c in enumerate(ran) if c == ("torch", 2)]
    assert two[:2] == [1, 5]  # every 4th call of the size probes the other candidate
    switched = two[2]  # the second fresh sample moves the median of 3
    assert switched <= 9 and choice.chosen == ("torch", 2)
    one_after = [i for i, c in enumerate(ran) if c == ("torch", 1) and i > switched]
    assert one_after and all(b - a == 4 for a, b in zip(one_after, one_after[1:]))  # probes only


class _ThreadBound(Enhancer):
    """Sleeps 20 ms when torch runs with ``slow_threads`` threads, else 1 ms."""

    name = "thread_bound"

    def __init__(self, slow_threads: int) -> None:
        super().__init__()
        self.slow_threads = slow_threads
        self.seen: list[int] = []

    def enhance(self, x: torch.Tensor) -> torch.Tensor:
        self.seen.append(torch.get_num_threads())
        time.sleep(0.02 if torch.get_num_threads() == self.slow_threads else 0.001)
        return x


@pytest.mark.parametrize("slow_threads,chosen", [(2, 1), (1, 2)])
def test_tuned_threads_take_the_faster_count_and_restore_the_processs(slow_threads, chosen):
    model = _ThreadBound(slow_threads)
    before = torch.get_num_threads()
    tuned = EnhancerRuntime(model, "torch", threads=2, tune_threads=True, timing_passes=3, reprobe_every=8)
    x = torch.rand(1, 3, 8, 8)
    for _ in range(16):
        assert torch.equal(tuned(x), x)
        assert torch.get_num_threads() == before
    assert tuned.thread_choices == {(8, 8): chosen} and tuned.choices == {(8, 8): "torch"}
    assert set(model.seen) == {1, 2}
    assert model.seen[-1] == chosen and sum(tuned.usage()["8x8"].values()) == len(model.seen) == 1 + 6 + 15  # first call: 1 + 3 timed passes of each


def test_without_tuning_or_with_one_thread_nothing_is_timed():
    x = torch.rand(1, 3, 8, 8)
    for runtime in (EnhancerRuntime(_ThreadBound(2), "torch", threads=2),
                    EnhancerRuntime(_ThreadBound(2), "torch", threads=1, tune_threads=True)):
        for _ in range(3):
            runtime(x)
        assert len(runtime.enhancer.seen) == 3 and set(runtime.enhancer.seen) == {runtime.threads}
        assert runtime.usage() == {"8x8": {f"torch/{runtime.threads}": 3}}


def test_auto_tunes_runtime_and_threads_together(tmp_path):
    model = _perturbed("zero_dce_pp")
    auto = EnhancerRuntime(model, "auto", tmp_path, threads=2, tune_threads=True, timing_passes=2)
    x = torch.rand(1, 3, 24, 24) * 0.3
    with torch.inference_mode():
        for _ in range(4):
            assert float((auto(x) - model(x)).abs().max()) <= 1e-5
    counts = auto.usage()["24x24"]
    assert set(counts) == {"onnxruntime/2", "onnxruntime/1", "torch/2", "torch/1"}
    assert sum(counts.values()) == 1 + 2 * 4 + 3


@pytest.mark.parametrize("threads,tuned", [("null", True), ("1", False)])
def test_the_stages_tune_threads_unless_a_count_is_given(tmp_path, monkeypatch, threads, tuned):
    from tae.stages import enhance, track
    from tae.stages.config import compose
    from tiny_benchmark import make_tiny_benchmark

    make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    seen: list[bool] = []
    run_jobs, run_tracking = enhance.run_jobs, track.run_tracking
    monkeypatch.setattr(enhance, "run_jobs", lambda fn, jobs, *a, **k: (
        seen.extend(j.tune_threads for j in jobs.values()), run_jobs(fn, jobs, *a, **k))[1])
    monkeypatch.setattr(track, "run_tracking", lambda jobs, *a, **k: (
        seen.extend(j.tune_threads for j in jobs), run_tracking(jobs, *a, **k))[1])
    common = ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
              f"paths.results={tmp_path / 'results'}", f"paths.models={tmp_path / 'models'}", "enhance.isolate=false",
              "track.isolate=false", "enhance.mlflow=false", "track.mlflow=false", "enhancer=gamma",
              f"enhance.torch_threads={threads}", f"track.torch_threads={threads}"]
    enhance.run(compose(common))
    assert not track.run(compose([*common, "tracker=kcf", "track.mode=online"])).failures
    assert seen == [tuned, tuned]
