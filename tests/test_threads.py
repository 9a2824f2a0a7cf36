"""Thread pools on a shared machine (issue 33): the cores a process may use (affinity, a
cgroup quota), the overrides, the passive OpenMP wait policy at the command line's entry
and in spawned actor processes, and the learner's share of the cores beside its actors."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from zeroplay.learn.actors import ActorSettings
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.process_actors import ProcessActors
from zeroplay.util import threads
from zeroplay.util.errors import UserError

ROOT = Path(__file__).resolve().parent.parent


def _cgroup(tmp_path: Path, files: dict[str, str], proc: str) -> tuple[Path, Path]:
    root = tmp_path / "cgroup"
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    (tmp_path / "proc_cgroup").write_text(proc)
    return root, tmp_path / "proc_cgroup"


def test_usable_cores_follow_the_affinity_and_a_smaller_quota():
    assert threads.usable_cores(affinity={0, 3, 5}, cpu_limit=64.0) == 3
    assert threads.usable_cores(affinity={0, 1, 2, 3}, cpu_limit=2.0) == 2
    assert threads.usable_cores(affinity={0, 1, 2, 3}, cpu_limit=1.5) == 1
    assert threads.usable_cores(affinity={0, 1}, cpu_limit=0.2) == 1  # never 0


def test_usable_cores_default_to_this_process_affinity(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {2, 7})
    monkeypatch.setattr(threads, "cgroup_cpu_limit", lambda: None)
    assert threads.usable_cores() == 2


def test_cgroup_v2_quota_is_read_along_the_process_path(tmp_path):
    root, proc = _cgroup(tmp_path, {"cpu.max": "max 100000\n",
                                    "job/cpu.max": "300000 100000\n",
                                    "job/task/cpu.max": "max 100000\n"}, "0::/job/task\n")
    assert threads.cgroup_cpu_limit(root, proc) == pytest.approx(3.0)


def test_cgroup_v2_without_a_quota_gives_none(tmp_path):
    root, proc = _cgroup(tmp_path, {"cpu.max": "max 100000\n"}, "0::/\n")
    assert threads.cgroup_cpu_limit(root, proc) is None
    assert threads.cgroup_cpu_limit(tmp_path / "missing", proc) is None


def test_cgroup_v1_quota_is_read(tmp_path):
    root, proc = _cgroup(tmp_path, {"cpu,cpuacct/cpu.cfs_quota_us": "150000\n",
                                    "cpu,cpuacct/cpu.cfs_period_us": "100000\n"},
                         "4:memory:/x\n2:cpu,cpuacct:/\n")
    assert threads.cgroup_cpu_limit(root, proc) == pytest.approx(1.5)
    root, proc = _cgroup(tmp_path / "none", {"cpu/cpu.cfs_quota_us": "-1\n",
                                             "cpu/cpu.cfs_period_us": "100000\n"},
                         "1:cpu:/\n")
    assert threads.cgroup_cpu_limit(root, proc) is None


def test_zeroplay_threads_wins_then_omp_num_threads_then_the_cores_left():
    assert threads.torch_threads(environ={}, cores=4, most=8) == 4
    assert threads.torch_threads(reserved=3, environ={}, cores=4, most=8) == 1
    assert threads.torch_threads(reserved=9, environ={}, cores=4, most=8) == 1
    assert threads.torch_threads(environ={}, cores=4) == threads.AUTOMATIC_MOST_THREADS == 1
    assert threads.torch_threads(environ={"OMP_NUM_THREADS": "3"}, cores=4) is None
    both = {"OMP_NUM_THREADS": "3", threads.THREADS_ENV: "2"}
    assert threads.torch_threads(reserved=3, environ=both, cores=4) == 2


@pytest.mark.parametrize("text", ["0", "two", "-1", "1.5"])
def test_a_bad_zeroplay_threads_is_one_line_error(text):
    with pytest.raises(UserError, match="ZEROPLAY_THREADS must be a whole number"):
        threads.thread_override({threads.THREADS_ENV: text})


def test_the_wait_policy_is_passive_unless_the_user_chose_one():
    environ: dict[str, str] = {}
    threads.prepare_process(environ)
    assert environ["OMP_WAIT_POLICY"] == "PASSIVE"
    environ = {"OMP_WAIT_POLICY": "ACTIVE"}
    threads.prepare_process(environ)
    assert environ["OMP_WAIT_POLICY"] == "ACTIVE"


def _run_cli(code: str, **env: str) -> str:
    environ = {k: v for k, v in os.environ.items()
               if k not in ("OMP_WAIT_POLICY", "OMP_NUM_THREADS", threads.THREADS_ENV)}
    environ.update(env, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


# The entry point, with the eval command replaced by one that reports what it found.
CLI_PROBE = """
import os, sys, zeroplay.cli.eval as command
def report(args):
    import torch
    print(os.environ.get("OMP_WAIT_POLICY"), torch.get_num_threads())
    return 0
command.run = report
from zeroplay.cli.main import main
sys.exit(main(["eval", "random", "--game", "tictactoe"]))
"""


def test_the_command_line_sets_the_passive_policy_and_sizes_torch_from_usable_cores():
    policy, count = _run_cli(CLI_PROBE).split()
    assert policy == "PASSIVE"
    assert int(count) == min(threads.usable_cores(), threads.AUTOMATIC_MOST_THREADS)
    # torch's own default (one thread a core) is not what the command line leaves
    assert int(_run_cli(CLI_PROBE, ZEROPLAY_THREADS="2").split()[1]) == 2


def test_the_command_line_keeps_the_user_settings():
    assert _run_cli(CLI_PROBE, OMP_WAIT_POLICY="ACTIVE", OMP_NUM_THREADS="1").split() == \
        ["ACTIVE", "1"]
    assert _run_cli(CLI_PROBE, OMP_NUM_THREADS="1", ZEROPLAY_THREADS="3").split()[1] == "3"


def test_the_learner_leaves_the_local_actors_their_cores(monkeypatch):
    from zeroplay.cli import selfplay

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv(threads.THREADS_ENV, raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5})
    monkeypatch.setattr(threads, "cgroup_cpu_limit", lambda: 4.0)
    monkeypatch.setattr(threads, "AUTOMATIC_MOST_THREADS", 8)  # sizing by cores alone
    before = torch.get_num_threads()
    try:
        selfplay.share_cores(ActorSettings(workers=1, threads=1))
        assert torch.get_num_threads() == 3  # 4 usable cores (the quota), 1 for the actor
        selfplay.share_cores(ActorSettings(workers=2, threads=2))
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def _environ_of(pid: int) -> dict[str, str]:
    """A process's environment as it started (Linux's /proc)."""
    for _ in range(100):
        raw = Path(f"/proc/{pid}/environ").read_bytes()
        if raw:
            break
        time.sleep(0.05)
    pairs = (item.split("=", 1) for item in raw.decode().split("\0") if "=" in item)
    return dict(pairs)


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs Linux's /proc")
def test_a_spawned_actor_gets_the_passive_wait_policy(monkeypatch):
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)  # as under the Python interface
    actors = ProcessActors(1, "tictactoe", SelfPlayConfig(games_per_iteration=2),
                           ActorSettings(workers=1, threads=1), "float32", 0)
    try:
        (actor,) = actors.actors.values()
        assert _environ_of(actor.process.pid).get("OMP_WAIT_POLICY") == "PASSIVE"
    finally:
        actors.close()

