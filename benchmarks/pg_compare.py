"""Equal wall time: each policy-gradient method's raw policy against the AlphaZero loop's.

Each method trains from scratch for the same wall time (a run folder per method; the run
is stopped by SIGTERM at the time limit, which leaves it at its last save), then the raw
policy (``--sims 0``) of its ``best.pt`` is measured:

* tic-tac-toe: the optimal-move rate over the 4,520 positions, and 200 games against random;
* Connect Four: the arena score against ``mcts:200`` and ``mcts:1000`` (``--games`` games,
  2-move random openings) and the mistake rate on the Pons sets (``--pons DIR``, read in
  place, e.g. /work/shared/benchmarks/connect4-pons/labels; the first ``--pons-limit`` of
  each set, every position counted).

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/pg_compare.py --game tictactoe \\
        --minutes 5 --out /tmp/compare-ttt-5

Runs one method at a time (one core each); results go to OUT/results.json and a table on
stdout (``--plot``: also OUT/comparison.png). ``--methods`` picks a subset (default:
reinforce a2c ppo trpo alphazero). ``--measure CHECKPOINT... [--out OUT]`` measures existing
networks instead (e.g. an AlphaZero run's 30-minute generation), into OUT/results.json too.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PG_METHODS = ("reinforce", "a2c", "a3c", "ppo", "trpo", "alphago")
METHODS = (*PG_METHODS, "alphazero")


def train(method: str, game: str, minutes: float, folder: Path,
          iterations: int | None, settings: tuple[str, ...] = ()) -> float:
    """Train ``method`` in ``folder`` for ``minutes`` of wall time (or until it has
    ``iterations``; None: the method's default, which a policy-gradient method may reach
    sooner; the AlphaZero loop goes on until the time is up); the seconds it ran."""
    if method == "alphazero":
        command = ["selfplay", "--game", game, "--run", str(folder), "--iterations",
                   str(iterations or 100000), "--quiet"]
    else:
        command = ["pg", "--algo", method, "--game", game, "--run", str(folder), "--quiet"]
        if iterations:
            command += ["--iterations", str(iterations)]
        for setting in settings:
            command += ["--set", setting]
    return run_for(command, minutes)


def run_for(command: list[str], minutes: float) -> float:
    """``zeroplay COMMAND...`` on one core until it ends or ``minutes`` pass (then SIGTERM:
    a run stops at its last save); the seconds it ran."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "NUMBA_NUM_THREADS": "1"}
    started = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "zeroplay", *command], env=env)
    try:
        process.wait(timeout=60.0 * minutes)
    except subprocess.TimeoutExpired:
        # SIGTERM, not SIGINT: a job started in the background of a shell ignores SIGINT
        # (and Python keeps it ignored). Both commands stop on SIGTERM as on Ctrl-C.
        process.send_signal(signal.SIGTERM)
        process.wait()
    return time.perf_counter() - started


def measure(game_name: str, checkpoint: Path, args: argparse.Namespace) -> dict:
    from zeroplay.evaluate.mistakes import evaluate_agent, load_positions
    from zeroplay.games import get_game
    from zeroplay.play.agents import RandomAgent, make_agent
    from zeroplay.play.arena import play_match

    game = get_game(game_name)
    raw = make_agent(str(checkpoint), game, seed=0, simulations=0)
    result: dict = {}
    if game.name == "tictactoe":
        evaluation = evaluate_agent(raw, load_positions(game))
        result["optimal_rate"] = 1.0 - evaluation.overall.mistake_rate
        match = play_match(game, raw, RandomAgent(game, 1), 200, seed=0)
        result["vs_random"] = match.as_dict()
        return result
    for simulations in (200, 1000):
        opponent = make_agent(f"mcts:{simulations}", game, seed=1)
        match = play_match(game, raw, opponent, args.games, opening_plies=2, seed=0)
        result[f"vs_mcts{simulations}"] = match.as_dict()
    if args.pons:
        positions = load_positions(game, [args.pons]).head(args.pons_limit)
        evaluation = evaluate_agent(raw, positions)
        result["pons_mistake_rate"] = evaluation.overall.mistake_rate
        result["pons_positions"] = evaluation.overall.positions
        result["pons_mistakes"] = evaluation.overall.mistakes
    return result


def read_results(path: Path | None) -> dict:
    """The rows measured so far (none without a file)."""
    return json.loads(path.read_text()) if path is not None and path.exists() else {}


def write_results(path: Path, results: dict) -> None:
    """Every row measured so far, rewritten after each new one."""
    path.write_text(json.dumps(results, indent=1) + "\n")


def mistake_shares(results: dict) -> list[tuple[str, float]]:
    """Each measured row's raw-policy mistake share, best first: Connect Four's on the Pons
    positions, tic-tac-toe's on its 4,520 (1 - the optimal-move rate)."""
    rows = []
    for name, row in results.items():
        if "pons_mistake_rate" in row:
            rows.append((name, float(row["pons_mistake_rate"])))
        elif "optimal_rate" in row:
            rows.append((name, 1.0 - float(row["optimal_rate"])))
    return sorted(rows, key=lambda item: item[1])


def plot(results: dict, title: str, path: Path) -> Path:
    """A bar a row: the raw policy's mistake share (``zeroplay report``'s matplotlib)."""
    from zeroplay.evaluate.report import finish_figure, pyplot

    rows = mistake_shares(results)
    fig, ax = pyplot().subplots(figsize=(7, 0.45 * len(rows) + 1.2))
    ax.barh([name for name, _ in rows][::-1], [100 * share for _, share in rows][::-1])
    for y, (_, share) in enumerate(rows[::-1]):
        ax.annotate(f"{100 * share:.1f}%", (100 * share, y), xytext=(3, 0),
                    textcoords="offset points", va="center", fontsize=8)
    ax.set_xlabel("raw policy's mistakes, % of positions")
    ax.set_title(title, fontsize=10)
    return finish_figure(fig, ax, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--game", choices=("tictactoe", "connect4"), required=True)
    parser.add_argument("--minutes", type=float, default=None, help="wall time per method")
    parser.add_argument("--methods", nargs="+", choices=METHODS,
                        default=["reinforce", "a2c", "ppo", "trpo", "alphazero"])
    parser.add_argument("--out", type=Path, default=None, help="a folder for the runs")
    parser.add_argument("--iterations", type=int, default=None,
                        help="iterations of every run (default: each method's own; a "
                        "policy-gradient run may then end before the time is up)")
    parser.add_argument("--set", dest="settings", action="append", default=[],
                        metavar="KEY=VALUE", help="a setting of every policy-gradient run "
                        "(zeroplay pg --set), e.g. a3c.actors=1")
    parser.add_argument("--games", type=int, default=40,
                        help="Connect Four arena games per opponent (default 40)")
    parser.add_argument("--pons", type=Path, default=None,
                        help="Connect Four: a folder of Pons label files (read in place)")
    parser.add_argument("--pons-limit", type=int, default=200,
                        help="the first N positions of each Pons set (default 200: the "
                        "1,200 of the learning issue's raw-network measure)")
    parser.add_argument("--measure", type=Path, nargs="+", default=None, metavar="CHECKPOINT",
                        help="only measure these checkpoints (e.g. an AlphaZero run's "
                        "30-minute generation), one JSON line each, and exit")
    parser.add_argument("--label", default=None,
                        help="with --measure and --out: the name of the one checkpoint's "
                        "row in OUT/results.json (default: FOLDER/STEM)")
    parser.add_argument("--plot", action="store_true",
                        help="also draw OUT/comparison.png: each row's raw mistake share")
    args = parser.parse_args(argv)
    if args.measure:
        if args.label and len(args.measure) > 1:
            parser.error("--label names one --measure checkpoint")
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)  # as the training path does
        results_path = args.out / "results.json" if args.out else None
        results = read_results(results_path)
        for checkpoint in args.measure:
            row = measure(args.game, checkpoint, args)
            print(json.dumps({"checkpoint": str(checkpoint), **row}), flush=True)
            results[args.label or f"{checkpoint.parent.name}/{checkpoint.stem}"] = row
        if results_path:
            write_results(results_path, results)
        return 0
    if args.out is None or args.minutes is None:
        parser.error("--minutes and --out are required to train")
    args.out.mkdir(parents=True, exist_ok=True)
    results_path = args.out / "results.json"
    results = read_results(results_path)
    for method in args.methods:
        folder = args.out / method
        if method in results:
            continue  # measured already (the script resumes where it stopped)
        if folder.exists():
            print(f"{folder} exists without a result: remove it to measure {method} again",
                  file=sys.stderr)
            return 2
        print(f"training {method} for {args.minutes:g} minutes ...", file=sys.stderr,
              flush=True)
        seconds = train(method, args.game, args.minutes, folder, args.iterations,
                        tuple(args.settings))
        best = folder / "best.pt"
        if not best.exists():
            results[method] = {"seconds": seconds, "error": "no best.pt"}
        else:
            results[method] = {"seconds": round(seconds, 1),
                               **measure(args.game, best, args)}
        write_results(results_path, results)
    print(f"{args.game}, {args.minutes:g} minutes of training each, raw policy (--sims 0):")
    for method, row in results.items():
        cells = [f"{method:10}"]
        if "optimal_rate" in row:
            vs = row["vs_random"]
            cells.append(f"optimal {row['optimal_rate']:.1%}  vs random "
                         f"{vs['wins']}-{vs['draws']}-{vs['losses']}")
        for key in ("vs_mcts200", "vs_mcts1000"):
            if key in row:
                cells.append(f"{key[3:]} score {row[key]['score']:.2f}")
        if "pons_mistake_rate" in row:
            cells.append(f"Pons mistakes {row['pons_mistake_rate']:.1%}")
        if "error" in row:
            cells.append(row["error"])
        print("  ".join(cells))
    if args.plot:
        title = f"{args.game}, {args.minutes:g} minutes of training each, raw policy"
        print(f"wrote {plot(results, title, args.out / 'comparison.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
