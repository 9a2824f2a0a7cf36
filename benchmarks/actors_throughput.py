"""Self-play in the learner's process against actors in other processes and Ray actors: the
same run, one after another, each from scratch in a fresh folder.

    python benchmarks/actors_throughput.py [--game tictactoe] [--workers 2]
        [--modes inprocess,workers,ray] [--iterations N] [--config FILE] [--out DIR]
        [--learner-threads 1] [--record docs/results/actors_throughput.json]

For every mode: the wall time of the whole command (process start to exit, Ray's start
included), positions made (self-play samples) and used (drawn for training) a second over
the iterations and made in the steady state (iterations 2 to N-1), the actors' own
positions a second, and the final network's raw mistakes on the game's labelled positions.
For tic-tac-toe, also the raw policy against ``perfect`` over 200 games. Run from the
repository root with ``PYTHONPATH=.``; run nothing else heavy meanwhile. ``--record PATH``
appends the runs as a record (docs/results/README.md); the figures are in docs/RESULTS.md,
"Actors".
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from zeroplay.evaluate.records import make_record, write_record
from zeroplay.util.errors import UserError

MODES = {"inprocess": [], "workers": ["--workers", "{n}"], "ray": ["--ray", "--workers", "{n}"]}


def steady_rate(metrics: list[dict]) -> float | None:
    """Positions made a second over iterations 2 to N-1: without the first (processes
    starting, compiled code loading) and the last (remote actors have no next iteration to
    play while the learner trains); None below 4 iterations."""
    middle = metrics[1:-1]
    if len(middle) < 2:
        return None
    return (sum(m["selfplay"]["positions"] for m in middle)
            / sum(m["seconds"]["total"] for m in middle))


def run_mode(mode: str, args: argparse.Namespace, folder: Path) -> dict:
    command = [sys.executable, "-m", "zeroplay", "selfplay", "--game", args.game, "--run",
               str(folder), "--quiet", *(a.format(n=args.workers) for a in MODES[mode])]
    if args.iterations:
        command += ["--iterations", str(args.iterations)]
    if args.config:
        command += ["--config", args.config]
    env = {**os.environ, "OMP_NUM_THREADS": str(args.learner_threads)}
    started = time.perf_counter()
    subprocess.run(command, check=True, env=env)
    wall = time.perf_counter() - started
    metrics = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    config = (folder / "config.toml").read_text()
    batch = int(re.search(r"^batch_size = (\d+)", config, re.M).group(1))
    seconds = sum(m["seconds"]["total"] for m in metrics)
    made = sum(m["selfplay"]["positions"] for m in metrics)
    used = metrics[-1]["training_steps"] * batch
    actor_rates = [row["positions_per_second"] for m in metrics if m.get("actors")
                   for row in m["actors"]["per_actor"]]
    result = {"mode": mode, "wall_seconds": wall, "iterations": len(metrics),
              "games": sum(m["selfplay"]["games"] for m in metrics),
              "made_per_second": made / seconds, "used_per_second": used / seconds,
              "steady_made_per_second": steady_rate(metrics),
              "actor_positions_per_second": (sum(actor_rates) / len(actor_rates)
                                             if actor_rates else None),
              "ground_truth": metrics[-1]["ground_truth"]}
    if args.game == "tictactoe":
        match = subprocess.run(
            [sys.executable, "-m", "zeroplay", "arena", str(folder / "best.pt"), "perfect",
             "--game", "tictactoe", "--sims", "0", "--games", "200", "--json"],
            check=True, capture_output=True, text=True, env=env).stdout
        result["vs_perfect"] = json.loads(match)
    return result


def mode_name(mode: str, workers: int) -> str:
    return {"inprocess": "in-process", "workers": f"`--workers {workers}`",
            "ray": f"`--ray --workers {workers}`"}[mode]


def actors_record(results: list[dict], game: str, learner_threads: int, workers: int) -> dict:
    """The record of a run's modes, a table row each."""
    runs = []
    for result in results:
        outcome = []
        truth = result.get("ground_truth")
        if truth:
            outcome.append(f"{truth['mistakes']:,} of {truth['positions']:,} raw mistakes")
        versus = result.get("vs_perfect")
        if versus:
            outcome.append(f"{versus['wins']}-{versus['draws']}-{versus['losses']} "
                           "against `perfect`")
        runs.append({"run": f"{game}, {mode_name(result['mode'], workers)}",
                     "learner_threads": learner_threads,
                     "wall_seconds": result["wall_seconds"], "games": result["games"],
                     "iterations": result["iterations"],
                     "made_per_second": result["made_per_second"],
                     "steady_made_per_second": result["steady_made_per_second"],
                     "used_per_second": result["used_per_second"],
                     "per_actor": result["actor_positions_per_second"],
                     "result": "; ".join(outcome)})
    sample = {"runs": 1, "configuration": "the game's default, from scratch",
              "made_used": "positions a second over the iterations"}
    return make_record("actors-throughput", {"runs": runs}, sample)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--game", default="tictactoe")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--modes", default="inprocess,workers,ray")
    parser.add_argument("--iterations", type=int, default=None)
    parser.add_argument("--config", default=None)
    parser.add_argument("--learner-threads", type=int, default=1)
    parser.add_argument("--out", default=None, help="keep the run folders here")
    parser.add_argument("--record", default=None, help="append a record to this file")
    args = parser.parse_args()
    results = []
    root = Path(args.out or tempfile.mkdtemp(prefix="zeroplay-actors-"))
    for mode in args.modes.split(","):
        folder = root / mode
        shutil.rmtree(folder, ignore_errors=True)
        result = run_mode(mode, args, folder)
        results.append(result)
        truth = result["ground_truth"]
        line = (f"{mode:9s}  wall {result['wall_seconds']:6.1f} s  {result['iterations']} "
                f"iterations, {result['games']} games  made {result['made_per_second']:7.1f}/s"
                f"  used {result['used_per_second']:8.1f}/s")
        if result["actor_positions_per_second"]:
            line += f"  per actor {result['actor_positions_per_second']:6.1f}/s"
        if truth:
            line += f"  raw mistakes {truth['mistakes']}/{truth['positions']}"
        if "vs_perfect" in result:
            v = result["vs_perfect"]
            line += f"  vs perfect {v['wins']}-{v['draws']}-{v['losses']}"
        print(line, flush=True)
        print(json.dumps(result), file=sys.stderr)
    if not args.out:
        shutil.rmtree(root)
    if args.record:
        try:
            write_record(Path(args.record), actors_record(results, args.game,
                                                          args.learner_threads, args.workers))
        except UserError as error:
            raise SystemExit(str(error)) from None


if __name__ == "__main__":
    main()
