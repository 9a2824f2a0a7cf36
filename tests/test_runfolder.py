"""Run folders of both kinds of run (``zeroplay selfplay``, ``zeroplay pg``): the lock is
held before anything is written, every rename is made durable, a changed configuration is
refused on resume (or applied and recorded when asked), the wall time counts committing
and loading, and a lost optimiser file is not silently replaced."""

from __future__ import annotations

import fcntl
import json
import os
import stat
import time
from pathlib import Path

import pytest
import torch
from tiny_runs import CPU_FLAGS, TINY, TINY_PG, set_flags, start_pg_run, start_selfplay_run

from zeroplay.cli.main import main
from zeroplay.learn.config import (
    to_toml,
)
from zeroplay.learn.replay import ReplayBuffer
from zeroplay.learn.run import Run
from zeroplay.net.network import NetworkConfig

PG_FLAGS = set_flags(TINY_PG)


def selfplay_command(folder: Path, config: Path, *flags: str) -> list[str]:
    return ["selfplay", "--game", "tictactoe", "--run", str(folder), "--config", str(config),
            "--quiet", *CPU_FLAGS, *flags]


def pg_command(folder: Path, *flags: str) -> list[str]:
    return ["pg", "--algo", "a2c", "--game", "tictactoe", "--run", str(folder), "--quiet",
            *PG_FLAGS, *flags]


def is_locked(folder: Path) -> bool:
    """Whether some open file holds the folder's lock (a new open file cannot take it)."""
    handle = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(handle)
    return False


# ---- the lock, before anything is written ----------------------------------------------------
@pytest.mark.parametrize("kind", ["selfplay", "pg"])
def test_the_folder_is_locked_before_anything_is_written(tmp_path, monkeypatch, kind):
    folder = tmp_path / "run"  # not there yet: the command makes it
    config = tmp_path / "tiny.toml"
    config.write_text(to_toml(TINY))
    unlocked = []
    real_replace = os.replace

    def replace_checking_the_lock(source, destination):
        if Path(destination).is_relative_to(folder) and not is_locked(folder):
            unlocked.append(Path(destination).name)
        real_replace(source, destination)

    monkeypatch.setattr(os, "replace", replace_checking_the_lock)
    command = (selfplay_command(folder, config, "--iterations", "1") if kind == "selfplay"
               else pg_command(folder, "--iterations", "2"))
    assert main(command) == 0
    assert (folder / "state.json").exists()
    assert unlocked == []  # every file renamed into place while the lock was held


def test_a_refused_new_run_leaves_no_folder(tmp_path, capsys):
    folder = tmp_path / "run"
    config = tmp_path / "bad.toml"
    config.write_text(to_toml(TINY).replace("simulations = 16", "simulations = 0", 1))
    assert main(selfplay_command(folder, config)) == 2
    assert "simulations" in capsys.readouterr().err
    assert not folder.exists()


# ---- every rename made durable ---------------------------------------------------------------
@pytest.mark.parametrize("kind", ["selfplay", "pg"])
def test_every_rename_into_the_folder_is_followed_by_a_directory_fsync(tmp_path, monkeypatch,
                                                                       kind):
    folder = tmp_path / "run"
    events: list[tuple] = []
    real_replace, real_fsync = os.replace, os.fsync

    def replace(source, destination):
        real_replace(source, destination)
        events.append(("rename", Path(destination)))

    def fsync(fd):
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            events.append(("dirsync", (info.st_dev, info.st_ino)))
        real_fsync(fd)

    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "fsync", fsync)
    if kind == "selfplay":
        start_selfplay_run(folder).run(1)
    else:
        start_pg_run(folder).run(2)
    renames = [i for i, event in enumerate(events) if event[0] == "rename"]
    assert len(renames) >= 5
    for i in renames:
        directory = events[i][1].parent
        identity = (directory.stat().st_dev, directory.stat().st_ino)
        assert events[i + 1:i + 2] == [("dirsync", identity)], events[i][1].name


# ---- a changed configuration on resume -------------------------------------------------------
def test_a_selfplay_resume_with_another_config_is_refused_naming_the_keys(tmp_path, capsys):
    folder, config = tmp_path / "run", tmp_path / "tiny.toml"
    config.write_text(to_toml(TINY))
    assert main(selfplay_command(folder, config, "--iterations", "1")) == 0
    assert main(selfplay_command(folder, config, "--iterations", "1")) == 0  # the same: fine
    capsys.readouterr()
    edited = tmp_path / "edited.toml"
    edited.write_text(to_toml(TINY).replace("simulations = 16", "simulations = 24", 1)
                      .replace("batch_size = 32", "batch_size = 16"))
    stored = (folder / "config.toml").read_text()
    assert main(selfplay_command(folder, edited, "--iterations", "2")) == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1
    assert "selfplay.simulations" in error and "training.batch_size" in error
    assert "--override-config" in error
    assert (folder / "config.toml").read_text() == stored
    assert json.loads((folder / "state.json").read_text())["iteration"] == 1  # no training


def test_a_selfplay_override_applies_the_config_and_records_it(tmp_path):
    folder, config = tmp_path / "run", tmp_path / "tiny.toml"
    config.write_text(to_toml(TINY))
    assert main(selfplay_command(folder, config, "--iterations", "1")) == 0
    edited = tmp_path / "edited.toml"
    edited.write_text(to_toml(TINY).replace("simulations = 16", "simulations = 24", 1))
    assert main(selfplay_command(folder, edited, "--iterations", "2",
                                 "--override-config")) == 0
    resumed = Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True)
    assert resumed.config.selfplay.simulations == 24 and resumed.iteration == 2
    changes = [json.loads(line) for line in
               (folder / "config_changes.jsonl").read_text().splitlines()]
    assert changes == [{"iteration": 1, "changes": {"selfplay.simulations": [16, 24]}}]
    # The network's shape cannot change under its checkpoints, flag or not.
    wider = tmp_path / "wider.toml"
    wider.write_text(to_toml(TINY).replace("channels = 8", "channels = 16"))
    assert main(selfplay_command(folder, wider, "--override-config")) == 2


def test_a_pg_resume_takes_the_same_settings_and_refuses_others(tmp_path, capsys):
    folder = tmp_path / "run"
    assert main(pg_command(folder, "--iterations", "2")) == 0
    assert main(pg_command(folder, "--iterations", "2")) == 0  # the same command resumes
    capsys.readouterr()
    assert main(pg_command(folder, "--iterations", "4", "--set", "update.entropy_beta=0.5",
                           "--seed", "7")) == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1
    assert "update.entropy_beta" in error and "seed" in error and "--override-config" in error
    assert json.loads((folder / "state.json").read_text())["iteration"] == 2
    assert main(pg_command(folder, "--iterations", "4", "--set", "update.entropy_beta=0.5",
                           "--override-config")) == 0
    from zeroplay.pg.config import from_toml

    assert from_toml((folder / "config.toml").read_text()).update.entropy_beta == 0.5
    changes = [json.loads(line) for line in
               (folder / "config_changes.jsonl").read_text().splitlines()]
    assert [c["iteration"] for c in changes] == [2]
    assert list(changes[0]["changes"]) == ["update.entropy_beta"]


# ---- wall time -------------------------------------------------------------------------------
SLOW = 0.5  # seconds added to each slowed write or read


def test_wall_seconds_count_the_commit_and_the_loading(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    real_replace, real_load = os.replace, ReplayBuffer.load

    def slow_state_write(source, destination):
        if Path(destination).name == "state.json":
            time.sleep(SLOW)
        real_replace(source, destination)

    def slow_load(self, *args):
        time.sleep(SLOW)
        real_load(self, *args)

    monkeypatch.setattr(os, "replace", slow_state_write)
    start_selfplay_run(folder).run(2)
    monkeypatch.setattr(ReplayBuffer, "load", slow_load)
    Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True,
             precision="float32").run(3)
    metrics = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    walls = [m["wall_seconds"] for m in metrics]
    steps = [m["seconds"]["total"] for m in metrics]
    # Iteration 2 came after iteration 1's slow commit, iteration 3 after the slow load
    # (iteration 2's commit ended a session whose time after it no commit could record).
    assert walls[1] - walls[0] >= steps[1] + SLOW
    assert walls[2] - walls[1] >= steps[2] + SLOW
    assert json.loads((folder / "state.json").read_text())["wall_seconds"] == walls[2]


def test_pg_elapsed_counts_the_loading(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    start_pg_run(folder).run(2)
    saved = json.loads((folder / "state.json").read_text())["seconds"]
    real_load = torch.load
    loads = []

    def slow_load(*args, **kwargs):
        loads.append(1)
        time.sleep(SLOW)
        return real_load(*args, **kwargs)

    monkeypatch.setattr(torch, "load", slow_load)
    from zeroplay.pg.run import PGRun

    run = PGRun.open(folder, "a2c", "tictactoe", quiet=True)
    monkeypatch.setattr(torch, "load", real_load)
    run.run(3)
    record = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()][-1]
    assert record["iteration"] == 3 and len(loads) >= 2
    assert record["elapsed"] - saved >= record["seconds"] + SLOW * len(loads)


# ---- a lost optimiser file ---------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["selfplay", "pg"])
def test_a_missing_optimizer_file_stops_the_resume(tmp_path, kind):
    from zeroplay.learn.run import RunError
    from zeroplay.pg.run import PGRun, PGRunError

    folder = tmp_path / "run"
    if kind == "selfplay":
        start_selfplay_run(folder).run(1)
    else:
        start_pg_run(folder).run(2)
    optimizers = list(folder.glob("optimizer*.pt"))
    assert len(optimizers) == 1
    optimizers[0].unlink()
    error = RunError if kind == "selfplay" else PGRunError
    with pytest.raises(error, match=f"{optimizers[0].name}.*missing"):
        if kind == "selfplay":
            Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True)
        else:
            PGRun.open(folder, "a2c", "tictactoe", quiet=True)


def test_a_run_started_from_init_resumes_with_its_starting_command(tmp_path):
    """--init's checkpoint, not --config, gave the run its network: the same command with
    both resumes, where the network settings differ only from the config file's."""
    from zeroplay.games import TICTACTOE
    from zeroplay.net.checkpoint import save_checkpoint
    from zeroplay.net.network import PolicyValueNet

    init = tmp_path / "start.pt"
    save_checkpoint(init, PolicyValueNet(TICTACTOE, NetworkConfig(blocks=1, channels=4,
                                                                  value_hidden=4)), 0, 0)
    folder = tmp_path / "run"
    Run.open(folder, "tictactoe", TINY, torch.device("cpu"), quiet=True, init=init,
             precision="float32").run(1)
    resumed = Run.open(folder, "tictactoe", TINY, torch.device("cpu"), quiet=True, init=init,
                       precision="float32")
    assert resumed.iteration == 1 and resumed.config.network.channels == 4
