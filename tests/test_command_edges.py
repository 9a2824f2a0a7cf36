"""Commands that used to do the wrong thing quietly (issue 33, item 5): a run already past
``--iterations``, a run folder that cannot be made or written, ``--ray`` without Ray, and a
shipped network that only ``play`` could find."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from tiny_runs import TINY

from zeroplay.cli.main import main
from zeroplay.learn.config import GatingConfig, SelfPlayConfig, to_toml

ROOT = Path(__file__).resolve().parent.parent
# Smaller still than TINY: two games an iteration, one training step, no gating match.
QUICK = replace(TINY, iterations=2,
                selfplay=SelfPlayConfig(games_per_iteration=2, simulations=4),
                training=replace(TINY.training, steps_per_iteration=1),
                gating=GatingConfig(games=0, always_promote=True))
PG_FLAGS = ["--set=network.blocks=0", "--set=network.channels=8",
            "--set=network.value_hidden=8", "--set=update.games_per_update=8",
            "--set=evaluation.every=2", "--set=evaluation.random_games=2",
            "--set=evaluation.perfect_games=2"]
CPU = ["--precision", "float32", "--device", "cpu"]


def selfplay_args(folder: Path, *flags: str) -> list[str]:
    return ["selfplay", "--game", "tictactoe", "--run", str(folder), "--quiet", *CPU, *flags]


def pg_args(folder: Path, *flags: str) -> list[str]:
    return ["pg", "--algo", "a2c", "--game", "tictactoe", "--run", str(folder), "--quiet",
            *flags]


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def new_run_args(kind: str, folder: Path, tmp_path: Path) -> list[str]:
    """A command that would start a new tiny run of ``kind`` in ``folder``."""
    if kind == "pg":
        return pg_args(folder, *PG_FLAGS, "--iterations", "2")
    config = tmp_path / "quick.toml"
    config.write_text(to_toml(QUICK))
    return selfplay_args(folder, "--config", str(config))


# ---- a run already past --iterations ---------------------------------------------------------
def test_selfplay_past_the_asked_iteration_says_so_and_exits_2(tmp_path, capsys):
    folder = tmp_path / "run"
    assert main(new_run_args("selfplay", folder, tmp_path)) == 0  # two iterations
    state = (folder / "state.json").read_bytes()
    capsys.readouterr()
    assert main(selfplay_args(folder, "--iterations", "1")) == 2
    err = one_line_error(capsys)
    assert "already at iteration 2" in err and "--iterations 1" in err
    assert (folder / "state.json").read_bytes() == state  # nothing trained
    # At the asked iteration already: nothing to do, and said so.
    assert main(["selfplay", "--game", "tictactoe", "--run", str(folder), *CPU,
                 "--iterations", "2"]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_pg_past_the_asked_iteration_says_so_and_exits_2(tmp_path, capsys):
    folder = tmp_path / "run"
    assert main(pg_args(folder, *PG_FLAGS, "--iterations", "4")) == 0
    state = json.loads((folder / "state.json").read_text())
    assert state["iteration"] == 4
    capsys.readouterr()
    assert main(pg_args(folder, "--iterations", "2")) == 2
    err = one_line_error(capsys)
    assert "already at iteration 4" in err and "--iterations 2" in err
    assert json.loads((folder / "state.json").read_text()) == state


# ---- a run folder that cannot be made or written ---------------------------------------------
@pytest.mark.parametrize("kind", ["selfplay", "pg"])
def test_a_run_folder_that_cannot_be_made_is_refused_in_one_line(tmp_path, capsys, kind):
    regular_file = tmp_path / "notes.txt"
    regular_file.write_text("not a folder")
    # Both fail for root too: a folder under a regular file, and one in /proc.
    for folder in (regular_file / "run", Path("/proc/zeroplay-run")):
        assert main(new_run_args(kind, folder, tmp_path)) == 2
        err = one_line_error(capsys)
        assert str(folder) in err and "cannot make the run folder" in err
    assert regular_file.read_text() == "not a folder"


def chmod_denies(folder: Path) -> bool:
    """Whether this process is refused a new file in ``folder`` (mode 0o500): root (with its
    capability to override file modes) is not."""
    try:
        (folder / "probe").touch()
    except PermissionError:
        return True
    (folder / "probe").unlink()
    return False


@pytest.mark.parametrize("kind", ["selfplay", "pg"])
def test_an_unwritable_run_folder_is_refused_before_any_work(tmp_path, capsys, kind,
                                                             monkeypatch):
    import zeroplay.learn.run

    folder = tmp_path / "run"
    folder.mkdir()
    folder.chmod(0o500)
    if not chmod_denies(folder):
        folder.chmod(0o700)
        pytest.skip("this user writes in a folder whatever its mode (root)")
    built = []  # a network built means the work began
    real_init = zeroplay.learn.run.PolicyValueNet.__init__
    monkeypatch.setattr(zeroplay.learn.run.PolicyValueNet, "__init__",
                        lambda self, *a, **k: built.append(1) or real_init(self, *a, **k))
    try:
        assert main(new_run_args(kind, folder, tmp_path)) == 2
        err = one_line_error(capsys)
        assert "cannot write in the run folder" in err and str(folder) in err
        assert built == [] and list(folder.iterdir()) == []
    finally:
        folder.chmod(0o700)


# ---- --ray without Ray -----------------------------------------------------------------------
def test_ray_missing_is_refused_before_the_run_folder_is_made(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    folder = tmp_path / "run"
    assert main([*new_run_args("selfplay", folder, tmp_path), "--ray"]) == 2
    assert "pip install 'zeroplay[ray]'" in one_line_error(capsys)
    assert not folder.exists()


# ---- the shipped networks, by name, from any directory ---------------------------------------
def test_eval_takes_the_shipped_network_by_name_outside_the_checkout(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run(
        [sys.executable, "-m", "zeroplay", "eval", "tictactoe", "--game", "tictactoe",
         "--sims", "0", "--limit", "20", "--json"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stderr
    evaluation = json.loads(result.stdout)
    assert evaluation["agent"].startswith("tictactoe.pt (raw policy)")
    assert evaluation["overall"]["positions"] == 20


def test_every_command_that_takes_a_checkpoint_takes_a_shipped_name(tmp_path, monkeypatch,
                                                                     capsys):
    monkeypatch.chdir(tmp_path)  # no checkpoints/ folder here
    assert main(["arena", "tictactoe.pt", "random", "--game", "tictactoe", "--games", "2",
                 "--sims", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["games"] == 2
    monkeypatch.setattr(sys, "stdin", __import__("io").StringIO("1\n"))
    assert main(["analyze", "--game", "tictactoe", "--agent", "tictactoe", "--sims", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["best"] is not None
    pytest.importorskip("matplotlib", reason="report's plots are the optional 'report' extra")
    assert main(["report", "tictactoe", "--game", "tictactoe", "--sims", "0", "--limit", "20",
                 "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "mistakes_by_stage.png").is_file()


def test_selfplay_init_takes_a_shipped_name(tmp_path, monkeypatch):
    from zeroplay.net.checkpoint import load_checkpoint

    args = new_run_args("selfplay", tmp_path / "run", tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main([*args, "--init", "tictactoe", "--iterations", "1"]) == 0
    _, meta = load_checkpoint(tmp_path / "run" / "gen_0000.pt")
    assert Path(meta["extra"]["init"]).name == "tictactoe.pt"


def test_an_unknown_checkpoint_name_lists_the_shipped_ones(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["eval", "chess.pt", "--game", "tictactoe", "--sims", "0"]) == 2
    err = one_line_error(capsys)
    assert "chess.pt" in err and "connect4" in err and "tictactoe" in err
    assert main(["eval", "chess", "--game", "tictactoe", "--sims", "0"]) == 2
    err = one_line_error(capsys)
    shipped = ", ".join(sorted(path.stem for path in (ROOT / "checkpoints").glob("*.pt")))
    assert shipped.count(",") >= 2  # the three games ship a network each
    assert "unknown agent 'chess'" in err and f"shipped network: {shipped}" in err
    assert main(["selfplay", "--game", "tictactoe", "--run", str(tmp_path / "run"),
                 "--init", "chess", *CPU]) == 2
    assert "connect4" in one_line_error(capsys)
    assert not (tmp_path / "run").exists()
