"""How many threads zeroplay's processes use, and how their idle threads wait.

On a machine shared with other work, torch's OpenMP intra-op pool used to spin-wait between
operations, with one thread per core of the machine, whatever this process may use: beside
one busy process per core, ``zeroplay eval`` ran 6-60x slower and its CPU time grew several
times over (issue 33). So:

* ``prepare_process`` (the command line's entry, before torch is imported) sets
  ``OMP_WAIT_POLICY=PASSIVE``, unless the user set it: OpenMP's idle threads then sleep
  instead of spinning. Spawned actor processes inherit it (``prepare_child_processes``).
* ``torch_threads`` gives each process one intra-op thread by default
  (``AUTOMATIC_MOST_THREADS``: measured faster here quiet and busy alike), fewer than the
  cores this process may use (``usable_cores``: its CPU affinity, and a cgroup CPU quota
  where one is set) less those that local actor processes take, never fewer than one.
* Overrides, strongest first: ``ZEROPLAY_THREADS`` (torch threads of the command's own
  process; actors keep ``--actor-threads``), then an explicit ``OMP_NUM_THREADS`` (left to
  torch, as before), then the sizing above.

Passive waits alone cost a quiet machine speed (waking a sleeping thread costs more than a
spinning one): with two threads, ``eval checkpoints/connect4.pt --game connect4 --limit 40``
took 10.8 and 13.3 s quiet passive against 5.9 s with ``OMP_WAIT_POLICY=ACTIVE`` on the
2-core AMD EPYC VM (``benchmarks/busy_machine.py``; docs/results/busy_machine.json). One
thread has no pool to wait in, which is why it is the default.

The Python interface (``import zeroplay``) sets none of this in the caller's process: a
notebook's torch may already be loaded, and its thread settings are its own. Actor processes
that it starts (``Run`` with actors, A3C) do get the passive wait policy, unless the caller's
environment names one.
"""

from __future__ import annotations

import math
import os
from collections.abc import MutableMapping
from pathlib import Path

from zeroplay.util.errors import UserError

THREADS_ENV = "ZEROPLAY_THREADS"
# Torch threads a process takes by itself. One: zeroplay's networks are small and its search
# runs in one compiled thread, so a second intra-op thread mostly waits. On the 2-core AMD
# EPYC VM (benchmarks/busy_machine.py, 2026-12-19, one run each) one thread with OpenMP's
# default waits took eval 9.3 s quiet and 12.9 s beside the hog, tic-tac-toe training 11.4 s
# and 23.1 s, against 13.8 / 17.3 s and 20.2 / 28.9 s for two passive threads and 8.9 / 32.8 s
# and 14.1 / 50.4 s for two spinning ones. ``ZEROPLAY_THREADS`` asks for more.
AUTOMATIC_MOST_THREADS = 1
CGROUP_ROOT = Path("/sys/fs/cgroup")
PROC_CGROUP = Path("/proc/self/cgroup")


def cgroup_cpu_limit(root: Path = CGROUP_ROOT, proc_cgroup: Path = PROC_CGROUP
                     ) -> float | None:
    """The CPUs this process's cgroup may use (quota / period; the smallest along its
    path up to the root), or None where no quota is set or none can be read. Reads cgroup
    v2's ``cpu.max`` and v1's ``cpu.cfs_quota_us`` / ``cpu.cfs_period_us``."""
    limits = []
    for version, relative in _cgroup_paths(proc_cgroup):
        base = root if version == 2 else root / "cpu"
        if version == 1 and not base.is_dir():
            base = root / "cpu,cpuacct"
        folder = base / relative.lstrip("/")
        # The quota of every ancestor applies too; inside a container the path is often
        # "/" and the files sit at the mount point itself.
        for directory in [folder, *folder.parents]:
            if directory == base.parent:
                break
            limit = _read_limit(directory, version)
            if limit is not None:
                limits.append(limit)
    return min(limits) if limits else None


def _cgroup_paths(proc_cgroup: Path) -> list[tuple[int, str]]:
    try:
        lines = proc_cgroup.read_text().splitlines()
    except OSError:
        return [(2, "/"), (1, "/")]
    paths = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        if parts[0] == "0" and parts[1] == "":
            paths.append((2, parts[2]))
        elif "cpu" in parts[1].split(","):
            paths.append((1, parts[2]))
    return paths


def _read_limit(directory: Path, version: int) -> float | None:
    try:
        if version == 2:
            quota, period = (directory / "cpu.max").read_text().split()[:2]
            if quota == "max":
                return None
        else:
            quota = (directory / "cpu.cfs_quota_us").read_text().strip()
            period = (directory / "cpu.cfs_period_us").read_text().strip()
            if int(quota) < 0:  # -1: no quota
                return None
        return int(quota) / int(period) if int(period) > 0 else None
    except (OSError, ValueError):
        return None


def usable_cores(affinity: set[int] | None = None, cpu_limit: float | None = None) -> int:
    """The cores this process may run on: its CPU affinity, capped by a cgroup quota (1.5
    CPUs counts as 1: a second thread would only queue). Arguments replace what the system
    says (for tests)."""
    if affinity is None:
        try:
            affinity = os.sched_getaffinity(0)
        except (AttributeError, OSError):  # not on Linux
            affinity = set(range(os.cpu_count() or 1))
    cores = max(1, len(affinity))
    limit = cgroup_cpu_limit() if cpu_limit is None else cpu_limit
    if limit is not None:
        cores = min(cores, max(1, math.floor(limit)))
    return cores


def thread_override(environ: MutableMapping[str, str] = os.environ) -> int | None:
    """``ZEROPLAY_THREADS`` as a number, or None where it is not set."""
    text = environ.get(THREADS_ENV, "").strip()
    if not text:
        return None
    if not text.isdigit() or int(text) < 1:
        raise UserError(f"{THREADS_ENV} must be a whole number >= 1, got {text!r}")
    return int(text)


def torch_threads(reserved: int = 0, environ: MutableMapping[str, str] = os.environ,
                  cores: int | None = None, most: int | None = None) -> int | None:
    """Torch's intra-op threads for this process when ``reserved`` of the usable cores are
    left to other processes of the same run (local actors): ``ZEROPLAY_THREADS`` if set;
    None (leave torch alone) under an explicit ``OMP_NUM_THREADS``; else the cores left,
    at least 1 and at most ``most`` (default ``AUTOMATIC_MOST_THREADS``)."""
    override = thread_override(environ)
    if override is not None:
        return override
    if environ.get("OMP_NUM_THREADS", "").strip():
        return None
    cores = usable_cores() if cores is None else cores
    most = AUTOMATIC_MOST_THREADS if most is None else most
    return max(1, min(most, cores - reserved))


def set_torch_threads(reserved: int = 0) -> int:
    """Apply ``torch_threads(reserved)``; returns the thread count torch now has."""
    import torch

    threads = torch_threads(reserved)
    if threads is not None:
        torch.set_num_threads(threads)
    return torch.get_num_threads()


def prepare_process(environ: MutableMapping[str, str] = os.environ) -> None:
    """Before torch is imported: idle OpenMP threads sleep rather than spin (unless the
    user chose a wait policy), here and in every process started from here."""
    environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    thread_override(environ)  # a bad ZEROPLAY_THREADS fails here, in one line


def prepare_child_processes(environ: MutableMapping[str, str] = os.environ) -> None:
    """Before spawning actor processes: they inherit this environment, so set the passive
    wait policy in it (this process's OpenMP, if already started, is not changed)."""
    environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
