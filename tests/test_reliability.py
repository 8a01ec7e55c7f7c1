"""Faults and bad inputs: each gives a clear error or a named warning, never a silent wrong result,
a traceback of tae's own frames, or a file left behind (the catalogue of docs/reference/reliability.md)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from functools import partial
from pathlib import Path

import layouts
import numpy as np
import pytest

from tae.data import Sequence, write_frame
from tae.data.readers import collect_report, read_annotation, read_benchmark
from tae.errors import DataFormatError
from tae.jobs import LOCK_NAME, OutputLocked, _alive, _listed_pids, output_lock
from tae.nn.checkpoints import CheckpointError
from tae.trackers.runner import TrackJob, run_tracking
from tiny_benchmark import Sleepy, make_tiny_benchmark

# ------------------------------------------------------------------ frame pairing and sizes


def test_a_missing_frame_is_a_gap_naming_sequence_and_frame(tmp_path):
    root = layouts.uavdark135(tmp_path, "B", nest=False, with_att=False)
    (root / "data_seq" / "car1" / "00002.jpg").unlink()
    with pytest.raises(DataFormatError, match=r"sequence 'car1': frame numbering has a gap, missing 00002"):
        read_benchmark("uavdark135", root=root)


def test_a_frame_outside_the_numbering_is_an_error(tmp_path):
    root = layouts.uavdark135(tmp_path, "B", nest=False, with_att=False)
    folder = root / "data_seq" / "car1"
    (folder / "00002 copy.jpg").write_bytes((folder / "00002.jpg").read_bytes())
    with pytest.raises(DataFormatError, match=r"sequence 'car1': frame\(s\) 00002 copy.jpg do not fit the numbering"):
        read_benchmark("uavdark135", root=root)


def test_a_frame_number_given_twice_is_an_error(tmp_path):
    root = layouts.uavdark135(tmp_path, "B", nest=False, with_att=False)
    folder = root / "data_seq" / "car1"
    (folder / "0002.jpg").write_bytes((folder / "00002.jpg").read_bytes())
    with pytest.raises(DataFormatError, match=r"sequence 'car1': frame number given twice: 00002.jpg, 0002.jpg"):
        read_benchmark("uavdark135", root=root)


def test_a_trailing_count_mismatch_stays_a_warning(tmp_path):
    root = layouts.darktrack2021(tmp_path)  # person_9: 3 frames, 5 boxes, as published
    with collect_report() as report:
        bench = read_benchmark("darktrack2021", root=root)
    assert len(bench["person_9"]) == 3 and any("person_9" in w for w in report.warnings)


def test_a_frame_of_another_size_is_named_when_read(tmp_path):
    paths = layouts.frames(tmp_path / "s", 3, digits=4)
    write_frame(paths[2], np.zeros((20, 30, 3), np.uint8))
    seq = Sequence("s", tuple(paths), layouts.boxes(3), frame_size=layouts.SIZE)
    assert seq.frame(1).shape == (12, 16, 3)
    message = r"0003.jpg: frame of sequence 's' is 30x20, expected 16x12"
    with pytest.raises(DataFormatError, match=message):
        seq.frame(2)
    with pytest.raises(DataFormatError, match=message):
        list(seq.iter_frames())


# ------------------------------------------------------------------ numbers


@pytest.mark.parametrize(
    "text, message",
    [
        ("1,2,3,4\n1,,2,3,4\n", r"a.txt:2: expected 4 values x,y,w,h, got 5 values \(field 2 is empty\)"),
        ("1,2,3,4\n1,,2,3\n", r"a.txt:2: field 2 is empty"),
        ("1,2,3,4\n1,2,inf,4\n", r"a.txt:2: field 3 'inf' is infinite"),
        ("1,2,3,4\n-Infinity 2 3 4\n", r"a.txt:2: field 1 '-Infinity' is infinite"),
    ],
)
def test_empty_fields_and_infinite_values_are_errors(tmp_path, text, message):
    path = tmp_path / "a.txt"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=message):
        read_annotation(path)


# ------------------------------------------------------------------ pysot JSON


def _pysot(tmp_path, entries: dict | str):
    layouts.frames(tmp_path / "v" / "img", 2, digits=4)
    text = entries if isinstance(entries, str) else json.dumps(entries, indent=1)
    (tmp_path / "x.json").write_text(text)
    return tmp_path


def _video(**changes):
    return {"video_dir": "v", "init_rect": [1, 2, 3, 4], "img_names": ["v/img/0001.jpg", "v/img/0002.jpg"],
            "gt_rect": [[1, 2, 3, 4], [2, 3, 4, 5]], "attr": []} | changes


def test_pysot_json_refuses_a_link_out_of_the_root(tmp_path):
    outside = tmp_path / "outside"
    layouts.frames(outside, 1, digits=4)
    root = tmp_path / "root"
    _pysot(root, {"v": _video()})
    (root / "v" / "img" / "0002.jpg").unlink()
    os.symlink(outside / "0001.jpg", root / "v" / "img" / "0002.jpg")
    with pytest.raises(DataFormatError, match=r"x.json: frame .*0002.jpg is a link to .*outside/0001.jpg, outside "
                                              r"the benchmark root"):
        read_benchmark("pysot_json", root=root)


def test_pysot_json_accepts_a_link_inside_the_root(tmp_path):
    _pysot(tmp_path, {"v": _video()})
    (tmp_path / "v" / "img" / "0002.jpg").unlink()
    os.symlink(tmp_path / "v" / "img" / "0001.jpg", tmp_path / "v" / "img" / "0002.jpg")
    assert len(read_benchmark("pysot_json", root=tmp_path)["v"]) == 2


def test_pysot_json_duplicate_video_is_an_error(tmp_path):
    body = json.dumps(_video())
    _pysot(tmp_path, '{\n"v": ' + body + ',\n"w": ' + body + ',\n"v": ' + body + "\n}")
    with pytest.raises(DataFormatError, match=r"x.json:4: key 'v' appears twice"):
        read_benchmark("pysot_json", root=tmp_path)


@pytest.mark.parametrize(
    "absent, message",
    [
        (1, r"absent must be a list of 2 flags 0/1 \(one per frame\), got int 1"),
        ([1], r"absent must be a list of 2 flags 0/1 \(one per frame\), got a list of 1"),
        (["0", "1"], r"absent\[0\] is '0'; expected 0 or 1"),
        ([1, 2], r"absent\[1\] is 2; expected 0 or 1"),
    ],
)
def test_pysot_json_absent_is_validated(tmp_path, absent, message):
    _pysot(tmp_path, {"v": _video(absent=absent)})
    with pytest.raises(DataFormatError, match=r"x.json:2: video 'v': " + message):
        read_benchmark("pysot_json", root=tmp_path)


# ------------------------------------------------------------------ stopping a run: kill -9, Ctrl-C, a second run

TESTS = Path(__file__).resolve().parent
SRC = TESTS.parent / "src"

_RUN = textwrap.dedent("""
    import signal
    import sys
    from functools import partial
    from pathlib import Path
    from tae.errors import exit_status
    from tae.trackers.runner import TrackJob, run_tracking
    from tiny_benchmark import Sleepy, make_tiny_benchmark

    # a shell starts a foreground job with Ctrl-C at Python's default, whatever the test runner's
    # own OS-level disposition is (an exec'd child inherits an ignored SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    base = Path(sys.argv[1])
    bench = make_tiny_benchmark(base / "prepared", n_sequences=int(sys.argv[2]), n_frames=int(sys.argv[3]))
    jobs = [TrackJob(seq, base / "out", partial(Sleepy, float(sys.argv[4]))) for seq in bench]
    sys.exit(exit_status("track", lambda: run_tracking(jobs, base / "out", {"tracker": "sleepy"}, n_jobs=2, threads=1)
                         and None))
""")


def _start(tmp_path: Path, n_sequences: int, n_frames: int, seconds: float) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{TESTS}", "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", _RUN, str(tmp_path), str(n_sequences), str(n_frames), str(seconds)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_workers(lock: Path, proc: subprocess.Popen, count: int, timeout: float = 60.0) -> list[int]:
    """The worker PIDs listed in the lock file once ``count`` workers have started."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        pids = [p for p in _listed_pids(lock) if p != proc.pid]
        if len(pids) >= count:
            return pids
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("the workers did not start")


def _finished(out: Path) -> list[str]:
    return sorted(p.stem for p in out.glob("seq*.txt") if not p.stem.endswith("_time"))


def test_workers_exit_soon_after_their_parent_is_killed(tmp_path):
    proc = _start(tmp_path, n_sequences=4, n_frames=10, seconds=0.3)
    out = tmp_path / "out"
    workers = _wait_for_workers(out / LOCK_NAME, proc, 2)
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    killed = time.monotonic()
    proc.communicate()
    while any(_alive(p) for p in workers) and time.monotonic() - killed < 10:
        time.sleep(0.02)
    seconds = time.monotonic() - killed
    assert not any(_alive(p) for p in workers), f"workers {workers} outlived their parent by 10 s"
    assert seconds < 5.0
    # the rerun takes the lock the dead run left, removes its temp files and finishes every sequence
    (out / ".seq0.txt.12345.tmp").write_text("1,2")
    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=4, n_frames=10)
    jobs = [TrackJob(seq, out, partial(Sleepy, 0.0)) for seq in bench]
    outcome = run_tracking(jobs, out, {"tracker": "sleepy"}, n_jobs=1, threads=1, isolate=False)
    assert _finished(out) == ["seq0", "seq1", "seq2", "seq3"] and not outcome.failures
    assert not list(out.rglob("*.tmp")) and not (out / LOCK_NAME).exists()


def test_a_second_run_on_the_same_folder_is_refused_while_the_first_lives(tmp_path):
    proc = _start(tmp_path, n_sequences=2, n_frames=10, seconds=1.0)
    out = tmp_path / "out"
    try:
        _wait_for_workers(out / LOCK_NAME, proc, 1)
        with pytest.raises(OutputLocked, match=rf"out is in use by tae process {proc.pid} \(lock file .*\.tae\.lock\)"):
            with output_lock(out):
                pass
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def test_a_lock_listing_live_workers_of_a_dead_run_is_refused(tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        tmp_path.joinpath(LOCK_NAME).write_text(f"999999999\n{sleeper.pid}\n")
        with pytest.raises(OutputLocked, match=rf"worker process\(es\) {sleeper.pid} of an earlier run still live"):
            with output_lock(tmp_path, wait_s=0.2):
                pass
    finally:
        sleeper.kill()
        sleeper.wait()
    with output_lock(tmp_path, wait_s=0.2) as lock:
        assert _listed_pids(lock) == [os.getpid()]
    assert not lock.exists()


def test_ctrl_c_cancels_queued_work_stops_workers_and_exits_130(tmp_path):
    # 24 s of work on 2 workers: a loaded machine cannot finish it all between the first result and the signal
    proc = _start(tmp_path, n_sequences=12, n_frames=10, seconds=0.2)
    out = tmp_path / "out"
    workers = _wait_for_workers(out / LOCK_NAME, proc, 2)
    deadline = time.monotonic() + 60
    while not _finished(out) and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
    pressed = time.monotonic()
    _, err = proc.communicate(timeout=30)
    seconds = time.monotonic() - pressed
    assert proc.returncode == 130 and seconds < 5.0
    assert "Traceback" not in err
    assert err.rstrip().splitlines()[-1] == "tae track: interrupted; finished work is kept and a rerun resumes"
    assert not any(_alive(p) for p in workers)
    done = _finished(out)
    assert 1 <= len(done) < 12  # queued sequences were cancelled
    for name in done:  # what finished is intact
        assert len((out / f"{name}.txt").read_text().splitlines()) == 10
    assert not list(out.rglob("*.tmp")) and not (out / LOCK_NAME).exists()


# ------------------------------------------------------------------ stale outputs and blocking manifests


def _argv(tmp_path: Path, *extra: str) -> list[str]:
    return ["++dataset.name=tiny", f"paths.prepared={tmp_path / 'prepared'}", f"paths.data={tmp_path / 'data'}",
            f"paths.results={tmp_path / 'results'}", "track.isolate=false", "enhance.isolate=false",
            "track.mlflow=false", "enhance.mlflow=false", *extra]


def _touch(path: Path) -> None:
    """A re-prepared frame: same bytes, a later modification time."""
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))


def test_track_redoes_a_sequence_whose_frames_or_init_box_changed(tmp_path):
    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=3, n_frames=4)
    out = tmp_path / "out"

    def run(benchmark):
        jobs = [TrackJob(seq, out, partial(Sleepy, 0.0), settings={"tracker": "sleepy"}) for seq in benchmark]
        return run_tracking(jobs, out, {"tracker": "sleepy"}, n_jobs=1, threads=1, isolate=False)

    assert run(bench).ran == ["seq0", "seq1", "seq2"]
    assert run(bench).skipped == ["seq0", "seq1", "seq2"]
    _touch(bench["seq1"].frames[2])
    moved = bench["seq2"].gt.copy()
    moved[0, 0] += 1.0  # the ground truth's first box, re-annotated
    bench.sequences["seq2"] = Sequence("seq2", bench["seq2"].frames, moved, frame_size=bench["seq2"].frame_size)
    again = run(bench)
    assert again.ran == ["seq1", "seq2"] and again.skipped == ["seq0"]
    assert (out / "seq2.txt").read_text().splitlines()[0].startswith(f"{float(moved[0, 0])!r},")


def test_enhance_redoes_a_sequence_whose_source_frames_changed(tmp_path):
    from tae.stages import enhance
    from tae.stages.config import compose

    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=2, n_frames=3)
    assert sorted(enhance.run(compose(_argv(tmp_path, "enhancer=gamma")))) == ["seq0", "seq1"]
    assert enhance.run(compose(_argv(tmp_path, "enhancer=gamma"))) == {}
    _touch(bench["seq0"].frames[1])
    assert sorted(enhance.run(compose(_argv(tmp_path, "enhancer=gamma")))) == ["seq0"]


def test_a_failed_enhance_leaves_no_manifest_to_block_the_corrected_rerun(tmp_path, capsys):
    from tae.stages import enhance

    bench = make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=3)
    root = tmp_path / "data" / "enhanced" / "tiny" / "zero_dce_pp"
    noise = tmp_path / "noise.pth"
    noise.write_bytes(bytes(range(256)) * 8)
    assert enhance.main(_argv(tmp_path, "enhancer=zero_dce_pp", f"enhancer.weights={noise}")) == 1
    err = capsys.readouterr().err
    assert err.strip() == f"tae enhance: {noise}: cannot read as a PyTorch checkpoint: not a checkpoint (a 2048-byte file " \
                          "that is neither a torch zip archive nor a pickle)"
    assert not (root / "enhancer.json").exists()
    good = bench["seq0"].frames[0].read_bytes()
    bench["seq0"].frames[0].write_bytes(b"not a png")  # fails on the first frame, in the worker
    assert enhance.main(_argv(tmp_path, "enhancer=zero_dce_pp", "enhancer.scale_factor=6")) == 1
    assert not (root / "enhancer.json").exists() and not list(root.rglob("*.tmp"))
    bench["seq0"].frames[0].write_bytes(good)
    assert enhance.main(_argv(tmp_path, "enhancer=zero_dce_pp")) == 0  # other settings, not refused
    assert json.loads((root / "enhancer.json").read_text())["enhancer"]["scale_factor"] == 12


# ------------------------------------------------------------------ training checkpoints


def test_checkpoints_are_written_beside_their_final_name_and_fsynced(tmp_path, monkeypatch):
    import torch

    from tae.training.checkpoints import AtomicCheckpointIO

    synced, renamed = [], []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd) or real_fsync(fd))
    monkeypatch.setattr(os, "replace", lambda a, b: renamed.append((Path(a), Path(b))) or real_replace(a, b))
    AtomicCheckpointIO().save_checkpoint({"state_dict": {"w": torch.ones(2)}, "epoch": 0, "global_step": 1},
                                         tmp_path / "last.ckpt")
    ((tmp, final),) = renamed
    assert tmp.parent == final.parent == tmp_path and final.name == "last.ckpt" and len(synced) == 2  # file + folder
    assert torch.load(final, weights_only=True)["epoch"] == 0 and list(tmp_path.iterdir()) == [final]


def test_a_checkpoint_write_that_fails_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch):
    import torch

    from tae.training.checkpoints import AtomicCheckpointIO

    path = tmp_path / "last.ckpt"
    io = AtomicCheckpointIO()
    io.save_checkpoint({"state_dict": {}, "epoch": 0, "global_step": 1}, path)
    before = path.read_bytes()

    real_save = torch.save

    def full_disk(obj, target, *args, **kwargs):  # torch's zip writer, on a write that fails
        real_write = target.handle.write
        target.handle.write = lambda data: (real_write(data[:8]), exec("raise OSError(28, 'No space left on device')"))
        real_save(obj, target, *args, **kwargs)

    monkeypatch.setattr(torch, "save", full_disk)
    with pytest.raises(OSError, match=r"\[Errno 28\] No space left on device: '.*last.ckpt'"):
        io.save_checkpoint({"state_dict": {}, "epoch": 1, "global_step": 2}, path)
    assert path.read_bytes() == before and list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("content, message", [
    ("truncated", r"last.ckpt: cannot read as a PyTorch checkpoint: truncated or corrupt \(\d+ bytes"),
    ("noise", r"last.ckpt: cannot read as a PyTorch checkpoint: not a checkpoint \(a 1024-byte file"),
    ("state_dict", r"last.ckpt: not a training checkpoint \(expected keys state_dict, epoch, global_step; it holds \['w'\]\)"),
    ("other_model", r"last.ckpt: a checkpoint of another model \(0 weights missing, 0 unexpected, 1 of another shape, e.g. w\)"),
])
def test_resuming_from_a_bad_checkpoint_is_one_line_naming_it(tmp_path, content, message):
    import torch

    from tae.training.checkpoints import read_training_checkpoint

    path = tmp_path / "last.ckpt"
    good = {"state_dict": {"w": torch.ones(3)}, "epoch": 0, "global_step": 1}
    torch.save({"state_dict": {"w": torch.ones(2)}, "epoch": 0, "global_step": 1} if content == "other_model"
               else {"w": torch.ones(2)} if content == "state_dict" else good, path)
    if content == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif content == "noise":
        path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(CheckpointError, match=message) as err:
        read_training_checkpoint(path, {"w": (3,)})
    assert "\n" not in str(err.value) and "weights_only" not in str(err.value)


def test_resume_true_on_a_truncated_last_ckpt_names_the_file(tmp_path):
    import torch

    from tae.data import load_index
    from tae.enhancers import load_enhancer
    from tae.training import EnhancerDataModule, EnhancerModule, fit
    from toy_benchmark import build_toy_benchmark

    toy = build_toy_benchmark(tmp_path / "toy", with_high=True)

    def train(resume: bool) -> None:
        torch.manual_seed(0)
        dm = EnhancerDataModule(load_index(toy), crop={"crop_size": 32}, batch_size=4, frame_stride=3, val_fraction=0)
        fit(EnhancerModule(load_enhancer("tae").train(), {"lr": 1e-3}), dm, tmp_path / "run", epochs=1, resume=resume,
            trainer_options={"accelerator": "cpu", "enable_progress_bar": False, "limit_train_batches": 1})

    train(resume=False)
    last = tmp_path / "run" / "last.ckpt"
    assert sorted(p.name for p in last.parent.glob("*.ckpt")) == ["best.ckpt", "last.ckpt"]
    assert not list(last.parent.glob(".*.tmp"))
    last.write_bytes(last.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match=r"run/last.ckpt: cannot read as a PyTorch checkpoint: truncated or corrupt \(1000 bytes"):
        train(resume=True)


# ------------------------------------------------------------------ MLflow database created by parallel jobs

_ENSURE = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    import mlflow.tracking
    from tae.tracking import ensure_experiment, pipeline_parent
    go = Path(sys.argv[2])
    while not go.exists():  # every process imported mlflow: now all create the database at once
        time.sleep(0.005)
    print(ensure_experiment("tae", uri=sys.argv[1], root=go.parent), pipeline_parent("tae", uri=sys.argv[1]))
""")


@pytest.mark.slow  # three processes importing mlflow
def test_parallel_jobs_create_the_mlflow_database_once(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    # DVC_STAGE: as stages of one `dvc repro` (a stage run on its own has no parent run)
    env = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1", "DVC_ROOT": str(tmp_path), "DVC_STAGE": "train"}
    env.pop("MLFLOW_TRACKING_URI", None)
    env.pop("TAE_PARENT_RUN_ID", None)
    procs = [subprocess.Popen([sys.executable, "-c", _ENSURE, uri, str(tmp_path / "go")], env=env, cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    time.sleep(2.0)
    (tmp_path / "go").touch()
    results = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [err[-2000:] for _, err in results]
    assert len({out.strip() for out, _ in results}) == 1  # one experiment, one parent run


# ------------------------------------------------------------------ a full disk

_FULL_DISK = textwrap.dedent("""
    import resource, signal, sys
    from pathlib import Path
    from tae.stages import enhance
    from tiny_benchmark import make_tiny_benchmark

    base = Path(sys.argv[1])
    make_tiny_benchmark(base / "prepared", n_sequences=2, n_frames=3, size=(96, 64))
    argv = ["++dataset.name=tiny", f"paths.prepared={base / 'prepared'}", f"paths.data={base / 'data'}",
            "enhance.isolate=false", "enhance.mlflow=false", "enhancer=gamma"]
    enhance.run  # imported before the limit: no byte-code file to write later
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG) like one on a full disk
    resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))
    sys.exit(enhance.main(argv))
""")


@pytest.mark.parametrize("debug", [False, True])
def test_a_full_disk_leaves_no_temp_file_and_loses_no_failure(tmp_path, debug):
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{TESTS}", "OMP_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("HYDRA_FULL_ERROR", None)
    env["TAE_DEBUG"] = "1" if debug else "0"
    proc = subprocess.run([sys.executable, "-c", _FULL_DISK, str(tmp_path)], env=env, capture_output=True, text=True,
                          timeout=300)
    root = tmp_path / "data" / "enhanced" / "tiny" / "gamma"
    assert proc.returncode == 1, proc.stderr[-3000:]
    tail = "the tracebacks follow" if debug else "TAE_DEBUG=1 prints the tracebacks"
    assert f"tae: cannot write {root / 'failures.log'} (File too large); {tail}" in proc.stderr
    for seq in ("seq0", "seq1"):  # one line per sequence, naming the file that could not be written
        assert re.search(rf"^tae enhance: {seq}: {re.escape(str(root / seq))}/\S+: File too large$", proc.stderr, re.M)
    assert ("OSError: [Errno 27] File too large" in proc.stderr) == debug and ("Traceback" in proc.stderr) == debug
    assert proc.stderr.rstrip().endswith(f"tae enhance: 2 sequence(s) failed: seq0, seq1 (tracebacks not kept: "
                                         f"{root / 'failures.log'} could not be written)")
    assert root.is_dir() and not [p for p in root.rglob("*") if p.name.endswith(".tmp") or p.name == ".tae.lock"]
    assert not list(root.glob("*_time.txt"))  # nothing is marked finished


def test_an_unwritable_output_is_one_line(capsys):
    from tae.errors import exit_status

    def read_only():
        raise OSError(30, "Read-only file system", "/data/enhanced/x/0001.png")

    assert exit_status("enhance", read_only) == 1
    assert capsys.readouterr().err == ("tae enhance: /data/enhanced/x/0001.png: Read-only file system (a read-only "
                                       "filesystem; point the output paths elsewhere)\n")


# ------------------------------------------------------------------ one-line configuration errors

REPO = TESTS.parent


@pytest.mark.parametrize("overrides, message", [
    (["foo=1"], "foo=1: unknown key 'foo' at the top level (keys: cluster, dataset, datasets, "),
    (["track.nosuch=1"], "track.nosuch=1: unknown key 'nosuch' in track (keys: channel_order, device, "),
    (["budget=banana"], "budget=banana: no such option in group 'budget' (available: cpu, paper, tiny)"),
    (["enhancer=nosuch"], "enhancer=nosuch: no such option in group 'enhancer' (available: clahe, "),
    (["tracker=nosuch"], "tracker=nosuch: no such option in group 'tracker' (available: "),
    (["model.lambda_loc=abc"], "model.lambda_loc=abc: expected a number, like the default 1.0"),
    (["train.batch_size=abc"], "train.batch_size=abc: expected an integer, like the default "),
    (["enhancer=gamma", "enhancer.gamma=abc"], "enhancer.gamma=abc: expected a number, like the default 0.5"),
    (["train.batch_size=0"], "train.batch_size=0: expected an integer >= 1"),
    (["train.optim.lr=-1"], "train.optim.lr=-1: expected a number > 0"),
    (["track.force=maybe"], "track.force=maybe: expected true or false, like the default False"),
    (["foo"], "Error parsing override 'foo': expected key=value, group=option, +key=value or ~key"),
])
def test_configuration_errors_are_one_line_and_exit_2(overrides, message, capsys):
    from tae.stages import track

    assert track.main(overrides) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tae track: {message}") and err.count("\n") == 1


@pytest.mark.parametrize("overrides, message", [
    (["foo=1"], "foo=1: unknown key 'foo' at the top level"),
    (["track.nosuch=1"], "track.nosuch=1: unknown key 'nosuch' in track"),
    (["enhancer=nosuch"], "enhancer=nosuch: no such option in group 'enhancer' (available: clahe, "),
    (["train.batch_size=abc"], "train.batch_size=abc: expected an integer, like the default "),
    (["train.optim.lr=-1"], "train.optim.lr=-1: expected a number > 0"),
])
def test_configuration_errors_from_params_yaml_are_one_line(overrides, message, capsys):
    from tae.stages import track

    assert track.main(["--params", str(REPO / "params.yaml"), *overrides]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tae track: {message}") and err.count("\n") == 1


def test_an_unknown_reader_option_names_the_accepted_ones(tmp_path, capsys):
    from tae.stages import prepare

    root = layouts.uavdark135(tmp_path / "data", "B", nest=False)
    argv = ["dataset=uavdark135", f"dataset.root={root}", f"paths.prepared={tmp_path / 'prepared'}",
            "+dataset.nosuch_option=1", "++mlflow.enabled=false"]
    assert prepare.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("tae prepare: dataset format 'uavdark135' has no option 'nosuch_option' (its options: ")
    assert err.count("\n") == 1


def test_clear_errors_come_without_a_traceback(tmp_path, capsys):
    from tae.stages import track

    paths = [f"paths.prepared={tmp_path / 'prepared'}", f"paths.results={tmp_path / 'results'}", "track.mlflow=false"]
    assert track.main(["++dataset.name=tiny", *paths]) == 1
    assert capsys.readouterr().err == (f"tae track: {tmp_path / 'prepared' / 'tiny' / 'index.json'}: index file does "
                                       "not exist (run `tae prepare` first)\n")
    make_tiny_benchmark(tmp_path / "prepared", n_sequences=1, n_frames=2)
    assert track.main(["++dataset.name=tiny", "track.split=nosuch", *paths]) == 2
    assert capsys.readouterr().err == "tae track: benchmark tiny has no split 'nosuch' (splits: test)\n"
    assert track.main(["--params", str(tmp_path / "nosuch.yaml")]) == 1
    assert capsys.readouterr().err == f"tae track: {tmp_path / 'nosuch.yaml'}: No such file or directory\n"
