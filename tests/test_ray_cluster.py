"""A real Ray cluster started the way docs/GUIDE.md ("A Ray cluster") says: a token made by
``ray get-auth-token --generate``, a head node by ``ray start --head``, and a one-iteration
``zeroplay selfplay --ray ADDRESS`` on it. Ray 2.61 refuses to start a head without a token
("Token authentication is enabled but no authentication token was found"), so this catches
docs that leave the token out as well as a ``--ray ADDRESS`` path that cannot connect."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import pytest
from tiny_runs import TINY

from zeroplay.learn.config import to_toml


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def ray_command() -> list[str]:
    # The ray script of this interpreter's environment, not whichever is first on PATH.
    script = Path(sys.executable).with_name("ray")
    return [str(script)] if script.exists() else [sys.executable, "-m", "ray.scripts.scripts"]


def has_token_auth(env: dict) -> bool:
    """Whether this Ray has token authentication (2.52 and later), hence the token step."""
    probe = subprocess.run([*ray_command(), "get-auth-token", "--help"], env=env,
                           capture_output=True, text=True, timeout=120)
    return probe.returncode == 0


def stop_cluster(head: subprocess.Popen, temp_dir: Path) -> None:
    """Stop this test's head node only: ``ray stop`` would stop every Ray on the machine.
    ``ray start --block`` stops the processes it started on SIGTERM; whatever still names
    this cluster's temp folder on its command line is then killed."""
    if head.poll() is None:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            head.kill()
            head.wait()
    deadline = time.monotonic() + 10
    while True:
        left = [pid for pid in _pids_naming(str(temp_dir)) if pid != os.getpid()]
        if not left:
            return
        final = time.monotonic() > deadline
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL if final else signal.SIGTERM)
        if final:
            return
        time.sleep(1)


def _pids_naming(text: str) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in command:
            pids.append(int(entry.name))
    return pids


GUIDE = Path(__file__).resolve().parent.parent / "docs" / "GUIDE.md"


def test_the_guide_makes_the_token_before_it_starts_the_head():
    # What the cluster test below does, the guide must say, in this order.
    text = GUIDE.read_text()
    section = text[text.index("**A Ray cluster.**"):]
    block = section[section.index("```sh"):section.index("```", section.index("```sh") + 5)]
    token = block.index("ray get-auth-token --generate")
    head = block.index("ray start --head --port 6379")
    join = block.index("ray start --address HEAD:6379")
    assert token < head < join and "--ray HEAD:6379" in block


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds its cluster's processes in /proc")
def test_a_selfplay_run_uses_a_ray_cluster_started_as_the_guide_says(tmp_path):
    pytest.importorskip("ray", reason="Ray is an extra: pip install -e '.[ray]'")
    # A short folder of its own: Ray's socket paths must stay under the 107-byte limit, and
    # a HOME of its own keeps the generated token out of the user's ~/.ray.
    base = Path(tempfile.mkdtemp(prefix="zp-ray-", dir="/tmp"))
    home, temp_dir = base / "home", base / "t"
    home.mkdir()
    env = {**os.environ, "HOME": str(home), "RAY_worker_niceness": "0",
           "OMP_NUM_THREADS": "1"}
    if has_token_auth(env):
        made = subprocess.run([*ray_command(), "get-auth-token", "--generate"], env=env,
                              capture_output=True, text=True, timeout=120)
        assert made.returncode == 0, made.stderr[-2000:]
        assert (home / ".ray" / "auth_token").is_file()
    port = free_port()
    # As the guide's `ray start --head --port 6379`, on free ports and a folder of its own so
    # as not to meet another Ray on this machine.
    head = subprocess.Popen(
        [*ray_command(), "start", "--head", "--port", str(port), "--block",
         "--temp-dir", str(temp_dir), "--num-cpus", "2", "--include-dashboard=false",
         "--dashboard-port", str(free_port()),
         "--dashboard-agent-listen-port", str(free_port()), "--disable-usage-stats"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        config = tmp_path / "tiny.toml"
        config.write_text(to_toml(replace(TINY, iterations=1)))
        folder = tmp_path / "run"
        command = [sys.executable, "-m", "zeroplay.cli.main", "selfplay", "--game", "tictactoe",
                   "--run", str(folder), "--config", str(config), "--quiet",
                   "--precision", "float32", "--device", "cpu",
                   "--ray", f"127.0.0.1:{port}", "--workers", "1"]
        deadline = time.monotonic() + 120
        while True:  # the head takes a few seconds to listen
            assert head.poll() is None, f"ray start failed: {head.stdout.read()[-2000:]}"
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert time.monotonic() < deadline, "the Ray head never listened"
            time.sleep(1)
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        metrics = [json.loads(line)
                   for line in (folder / "metrics.jsonl").read_text().splitlines()]
        assert [m["iteration"] for m in metrics] == [1]
        played = sum(row["games"] for row in metrics[0]["actors"]["per_actor"])
        assert played >= TINY.selfplay.games_per_iteration
        assert (folder / "best.pt").is_file()
    finally:
        stop_cluster(head, temp_dir)
        shutil.rmtree(base, ignore_errors=True)
