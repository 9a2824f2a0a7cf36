"""``zeroplay report``: PNG plots of a run folder and of checkpoints' mistake rates."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from zeroplay.evaluate.mistakes import evaluate_agent, solved_positions
from zeroplay.games import TICTACTOE
from zeroplay.play.agents import make_agent
from zeroplay.util.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def zeroplay(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def record(iteration: int, evaluation: bool, ground_truth: bool) -> dict:
    """One metrics.jsonl line as zeroplay.learn.run writes it (and the planned ground_truth)."""
    rng = np.random.default_rng(iteration)
    result = {
        "iteration": iteration, "generation": iteration, "best_generation": iteration - 1 +
        (iteration % 3 != 0), "promoted": iteration % 3 != 0,
        "policy_loss": 2.0 / iteration, "value_loss": 0.5 - 0.01 * iteration,
        "value_loss_by_stage": {"opening": 0.6, "middle": 0.5 - 0.01 * iteration, "end": 0.2},
        "policy_entropy": 1.9 - 0.05 * iteration, "target_entropy": 1.2,
        "selfplay": {"positions_per_second": 200 + 10 * rng.random()},
        "arena": {"games": 20, "wins": 9, "draws": 4, "losses": 7, "score": 0.55},
        "evaluation": None,
        "seconds": {"selfplay": 30.0, "training": 12.0, "arena": 3.0, "total": 45.0},
    }
    if evaluation and iteration % 2 == 0:
        result["evaluation"] = {"opponent": "mcts:1000", "games": 20, "wins": iteration,
                                "draws": 0, "losses": 20 - iteration,
                                "score": iteration / 20}
    if ground_truth:
        rate = 0.3 / iteration
        result["ground_truth"] = {"positions": 1000, "mistakes": round(1000 * rate),
                                  "mistake_rate": rate, "mistake_rate_low": 0.8 * rate,
                                  "mistake_rate_high": 1.2 * rate,
                                  "stages": {"opening": rate, "middle": 2 * rate, "end": rate}}
    return result


def write_run(folder: Path, iterations: int = 8, evaluation: bool = True,
              ground_truth: bool = True) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    lines = [json.dumps(record(i, evaluation, ground_truth)) for i in range(1, iterations + 1)]
    (folder / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    return folder


def assert_png(path: Path) -> None:
    plt = pytest.importorskip("matplotlib.pyplot")
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = plt.imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 500
    assert image[..., :3].std() > 0.05  # not a blank canvas


def test_run_report_writes_readable_pngs(tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib is the optional 'report' extra")
    from zeroplay.evaluate.report import report_run, wall_minutes

    run = write_run(tmp_path / "run")
    written, skipped = report_run(run)
    names = {p.name for p in written}
    assert names == {"strength.png", "losses.png", "entropy.png", "throughput.png",
                     "promotions.png"}
    assert skipped == []
    for path in written:
        assert path.parent == run / "report"
        assert_png(path)
    from zeroplay.evaluate.report import read_metrics

    assert wall_minutes(read_metrics(run))[-1] == pytest.approx(8 * 45 / 60)


def test_run_report_skips_what_is_absent(tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib is the optional 'report' extra")
    from zeroplay.evaluate.report import report_run

    run = write_run(tmp_path / "run", iterations=3, evaluation=False, ground_truth=False)
    written, skipped = report_run(run, tmp_path / "out")
    assert "strength.png" not in {p.name for p in written} and len(skipped) == 1
    assert all(p.parent == tmp_path / "out" for p in written)
    only_truth = write_run(tmp_path / "truth", iterations=3, evaluation=False)
    written, _ = report_run(only_truth)
    assert "strength.png" in {p.name for p in written}
    assert_png(only_truth / "report" / "strength.png")


def test_bad_run_folders_are_user_errors(tmp_path):
    from zeroplay.evaluate.report import read_metrics

    with pytest.raises(UserError, match=r"no metrics\.jsonl"):
        read_metrics(tmp_path)
    (tmp_path / "metrics.jsonl").write_text('{"iteration": 1}\n{oops\n')
    with pytest.raises(UserError, match="line 2"):
        read_metrics(tmp_path)


def test_mistakes_by_stage_plot(tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib is the optional 'report' extra")
    from zeroplay.evaluate.report import plot_mistakes_by_stage

    positions = solved_positions(TICTACTOE)
    evaluations = [evaluate_agent(make_agent(spec, TICTACTOE, seed=0), positions)
                   for spec in ("random", "perfect")]
    path = plot_mistakes_by_stage(evaluations, ["random", "perfect"], tmp_path / "m.png")
    assert_png(path)


def test_report_command_on_a_run_and_on_checkpoints(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="matplotlib is the optional 'report' extra")
    run = write_run(tmp_path / "run")
    result = zeroplay("report", str(run))
    assert result.returncode == 0, result.stderr
    assert (run / "report" / "losses.png").is_file()
    checkpoint = str(ROOT / "checkpoints" / "tictactoe.pt")
    result = zeroplay("report", checkpoint, checkpoint, "--game", "tictactoe", "--sims", "0",
                      "--out", str(tmp_path / "ckpt"))
    assert result.returncode == 0, result.stderr
    assert "overall" in result.stdout
    assert_png(tmp_path / "ckpt" / "mistakes_by_stage.png")
    from zeroplay.cli.main import main

    for args in (["report", str(tmp_path / "absent")], ["report", checkpoint],
                 ["report", str(run), checkpoint, "--game", "tictactoe"]):
        assert main(args) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_without_matplotlib_one_line_says_how_to_install(tmp_path):
    run = write_run(tmp_path / "run", iterations=2)
    # A module finder that refuses matplotlib, as if it were not installed.
    code = ("import sys\n"
            "class Refuse:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name.split('.')[0] == 'matplotlib':\n"
            "            raise ImportError(name)\n"
            "sys.meta_path.insert(0, Refuse())\n"
            "from zeroplay.cli.main import main\n"
            f"sys.exit(main(['report', {str(run)!r}]))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120, cwd=ROOT)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "pip install 'zeroplay[report]'" in result.stderr
