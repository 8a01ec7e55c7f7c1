"""A single-node SLURM on 127.0.0.1 from Debian's packages, for the cluster tests and for trying
`tae cluster cluster.executor=slurm` on one machine.

    python tools/local_slurm.py start [--dir /tmp/tae-slurm]   # prints `export SLURM_CONF=...`
    python tools/local_slurm.py status [--dir ...]
    python tools/local_slurm.py stop [--dir ...]

What runs, all as the current (root) user, every file under ``--dir``, every port a free one on
127.0.0.1 (so a system SLURM or another copy is never touched):

* ``munged`` with a fresh key and its own socket (``AuthInfo=socket=...``);
* ``mariadbd`` (a private data directory, TCP on 127.0.0.1) and ``slurmdbd`` over it, so ``sacct``
  has real job accounting: submitit reads job states with ``sacct``, and SLURM 22.05 (Debian 12)
  has no file-based accounting storage (``accounting_storage/filetxt`` is gone; ``jobcomp/filetxt``
  only feeds ``sacct --completion``, which submitit does not call);
* ``slurmctld`` and ``slurmd`` with a generated ``slurm.conf``: one node ``localhost`` with the CPUs,
  cores and memory ``slurmd -C`` reports, one partition ``debug``, ``ProctrackType=proctrack/linuxproc``
  and ``TaskPlugin=task/none`` (no cgroups in a container), ``DefMemPerCPU`` = memory / CPUs so a job
  without ``--mem`` does not take the whole node.

Packages: ``slurm-wlm munge mariadb-server slurmdbd`` (``ensure_packages`` installs them with
apt-get when run as root). ``start`` is idempotent: a running cluster in ``--dir`` is reused.
"""

from __future__ import annotations

import argparse
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

PACKAGES = ("slurm-wlm", "munge", "mariadb-server", "slurmdbd")
BINARIES = ("munged", "slurmctld", "slurmd", "slurmdbd", "mariadbd", "mariadb-install-db", "sbatch", "sacct")
DEFAULT_DIR = Path(os.environ.get("TAE_SLURM_DIR", "/tmp/tae-slurm"))
CLUSTER = "tae"
DAEMONS = ("slurmd", "slurmctld", "slurmdbd", "mariadbd", "munged")  # stop order


class SlurmUnavailable(RuntimeError):
    """The packages are missing and cannot be installed, or a daemon does not come up."""


@dataclass(frozen=True)
class LocalSlurm:
    directory: Path

    @property
    def conf(self) -> Path:
        return self.directory / "slurm.conf"

    def env(self) -> dict[str, str]:
        """The environment of a SLURM client (``sbatch``, ``squeue``, ``sacct``) of this cluster."""
        return {**os.environ, "SLURM_CONF": str(self.conf)}

    def pid_file(self, daemon: str) -> Path:
        return self.directory / f"{daemon}.pid"


def missing_binaries() -> list[str]:
    return [b for b in BINARIES if shutil.which(b) is None and not Path("/usr/sbin", b).exists()]


def ensure_packages() -> None:
    """Install the Debian packages where a binary is missing (root and apt-get needed)."""
    if not missing_binaries():
        return
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        raise SlurmUnavailable(f"missing {', '.join(missing_binaries())}; install {' '.join(PACKAGES)} (needs root and apt-get)")
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for args in (["apt-get", "update", "-q"], ["apt-get", "install", "-y", "-q", *PACKAGES]):
        done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=1200)
        if done.returncode != 0 and args[1] == "install":
            raise SlurmUnavailable(f"apt-get install {' '.join(PACKAGES)} failed: {done.stderr.strip()[-400:]}")
    if missing_binaries():
        raise SlurmUnavailable(f"still missing after apt-get: {', '.join(missing_binaries())}")


def _sbin(name: str) -> str:
    return shutil.which(name) or str(Path("/usr/sbin", name))


def _free_ports(count: int) -> list[int]:
    sockets = [socket.socket() for _ in range(count)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def _alive(pid_file: Path) -> bool:
    try:
        os.kill(int(pid_file.read_text().split()[0]), 0)
        return True
    except (OSError, ValueError, IndexError):
        return False


def _wait(check, what: str, log: Path | None, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.3)
    tail = log.read_text(errors="replace")[-1500:] if log and log.is_file() else ""
    raise SlurmUnavailable(f"{what} did not come up within {timeout:.0f} s{': ' + tail if tail else ''}")


def node_line() -> dict[str, str]:
    """``slurmd -C``'s description of this machine (CPUs, sockets, cores, threads, memory)."""
    out = subprocess.run([_sbin("slurmd"), "-C"], capture_output=True, text=True, check=True).stdout
    fields = dict(word.split("=", 1) for word in out.split("\n")[0].split() if "=" in word)
    return {k: fields[k] for k in ("CPUs", "Boards", "SocketsPerBoard", "CoresPerSocket", "ThreadsPerCore", "RealMemory")}


def slurm_conf(d: Path, ctld_port: int, slurmd_port: int, dbd_port: int, node: dict[str, str]) -> str:
    node_spec = " ".join(f"{k}={v}" for k, v in node.items())
    per_cpu = int(node["RealMemory"]) // int(node["CPUs"])
    return f"""# generated by tools/local_slurm.py: one node on 127.0.0.1
ClusterName={CLUSTER}
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={d}/munge.socket
CredType=cred/munge
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/slurmctld.log
SlurmdLogFile={d}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU={per_cpu}
ReturnToService=2
JobAcctGatherType=jobacct_gather/linux
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=127.0.0.1
AccountingStoragePort={dbd_port}
AccountingStoragePass={d}/munge.socket
NodeName=localhost NodeAddr=127.0.0.1 {node_spec} State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
"""


def slurmdbd_conf(d: Path, dbd_port: int, db_port: int, password: str) -> str:
    return f"""# generated by tools/local_slurm.py
AuthType=auth/munge
AuthInfo=socket={d}/munge.socket
DbdHost=localhost
DbdAddr=127.0.0.1
DbdPort={dbd_port}
SlurmUser=root
LogFile={d}/slurmdbd.log
PidFile={d}/slurmdbd.pid
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort={db_port}
StorageUser=slurm
StoragePass={password}
StorageLoc=slurm_acct_db
"""


def running(cluster: LocalSlurm) -> bool:
    """Every daemon alive and the controller answering."""
    if not cluster.conf.is_file() or not all(_alive(cluster.pid_file(d)) for d in DAEMONS):
        return False
    return subprocess.run(["sinfo", "-h"], env=cluster.env(), capture_output=True, timeout=30).returncode == 0


def start(directory: Path = DEFAULT_DIR) -> LocalSlurm:
    """Start (or reuse) the cluster in ``directory``; return it once a node is idle."""
    cluster = LocalSlurm(Path(directory).resolve())
    if running(cluster):
        return cluster
    ensure_packages()
    stop(cluster.directory)
    d = cluster.directory
    shutil.rmtree(d, ignore_errors=True)
    for sub in ("state", "spool"):
        (d / sub).mkdir(parents=True)
    d.chmod(0o755)  # munged wants its socket's folder searchable by all and writable by its owner alone
    db_port, dbd_port, ctld_port, slurmd_port = _free_ports(4)
    password = secrets.token_hex(12)
    key = d / "munge.key"
    key.write_bytes(secrets.token_bytes(1024))
    key.chmod(0o400)
    (d / "slurm.conf").write_text(slurm_conf(d, ctld_port, slurmd_port, dbd_port, node_line()))
    dbd = d / "slurmdbd.conf"  # slurmdbd reads it from beside $SLURM_CONF, and only when private
    dbd.write_text(slurmdbd_conf(d, dbd_port, db_port, password))
    dbd.chmod(0o600)
    env = cluster.env()

    def daemon(args: list[str]) -> None:
        done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            raise SlurmUnavailable(f"{' '.join(args[:1])} failed: {(done.stderr or done.stdout).strip()[-800:]}")

    daemon([_sbin("munged"), "--force", f"--socket={d}/munge.socket", f"--key-file={key}", f"--log-file={d}/munged.log",
            f"--pid-file={d}/munged.pid", f"--seed-file={d}/munged.seed"])
    daemon([_sbin("mariadb-install-db"), "--no-defaults", "--user=root", f"--datadir={d}/db", "--skip-test-db",
            "--auth-root-authentication-method=socket"])
    subprocess.Popen([_sbin("mariadbd"), "--no-defaults", "--user=root", f"--datadir={d}/db", f"--socket={d}/mysqld.socket",
                      f"--port={db_port}", "--bind-address=127.0.0.1", f"--pid-file={d}/mariadbd.pid",
                      f"--log-error={d}/mariadbd.log", "--innodb-buffer-pool-size=32M", "--skip-log-bin"],
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    _wait(lambda: (d / "mysqld.socket").exists() and _alive(d / "mariadbd.pid"), "mariadbd", d / "mariadbd.log")
    daemon(["mariadb", "--no-defaults", f"--socket={d}/mysqld.socket", "-u", "root", "-e",
            f"CREATE USER 'slurm'@'127.0.0.1' IDENTIFIED BY '{password}'; "
            "GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';"])
    daemon([_sbin("slurmdbd")])
    _wait(lambda: subprocess.run(["sacctmgr", "-n", "list", "cluster"], env=env, capture_output=True).returncode == 0,
          "slurmdbd", d / "slurmdbd.log")
    daemon(["sacctmgr", "-i", "add", "cluster", CLUSTER])
    daemon([_sbin("slurmctld")])
    daemon([_sbin("slurmd"), "-N", "localhost"])

    def idle() -> bool:
        out = subprocess.run(["sinfo", "-h", "-o", "%T"], env=env, capture_output=True, text=True)
        return out.returncode == 0 and out.stdout.strip() == "idle"

    _wait(idle, "the node (slurmd)", d / "slurmd.log")
    return cluster


def stop(directory: Path = DEFAULT_DIR) -> None:
    """Stop every daemon of the cluster in ``directory`` (by its pid file; nothing else is touched)."""
    d = Path(directory)
    for name in DAEMONS:
        pid_file = d / f"{name}.pid"
        if not _alive(pid_file):
            continue
        pid = int(pid_file.read_text().split()[0])
        os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 20
        while _alive(pid_file) and time.monotonic() < deadline:
            time.sleep(0.2)
        if _alive(pid_file):
            os.kill(pid, signal.SIGKILL)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="tools/local_slurm.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("start", "stop", "status"))
    parser.add_argument("--dir", type=Path, default=DEFAULT_DIR, help=f"state folder (default {DEFAULT_DIR})")
    args = parser.parse_args(argv)
    if args.action == "start":
        try:
            cluster = start(args.dir)
        except SlurmUnavailable as err:
            print(f"local_slurm: {err}", file=sys.stderr)
            return 1
        print(f"export SLURM_CONF={cluster.conf}")
    elif args.action == "stop":
        stop(args.dir)
    else:
        up = running(LocalSlurm(args.dir.resolve()))
        print("running" if up else "stopped")
        return 0 if up else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
