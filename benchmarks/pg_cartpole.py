"""REINFORCE on CartPole-v1, with and without the value baseline, over several seeds: the
episode at which the pole is first balanced for 200 steps (the text's claim: 100-200
episodes with a 64-unit network).

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/pg_cartpole.py --seeds 5 --episodes 1000
        [--record docs/results/cartpole.json]

Needs Gymnasium (pip install 'zeroplay[pg]'). Prints one line per run and a summary per
baseline; --json prints one JSON object instead; --record PATH appends a record
(docs/results/README.md) to PATH.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace

import torch

from zeroplay.evaluate.records import make_record, write_record
from zeroplay.pg.cartpole import cartpole_config, train_cartpole
from zeroplay.util.errors import UserError


def cartpole_record(results: dict[str, list], episodes: int, learning_rate: float,
                    seconds: float) -> dict:
    """The record of a run: per baseline, each seed's first 200-step episode (None: none
    within ``episodes``)."""
    figures = {"baselines": [{"baseline": baseline,
                              "episodes_to_200": [run["episodes_to_200"] for run in runs],
                              "seconds": [run["seconds"] for run in runs]}
                             for baseline, runs in results.items()],
               "seconds": round(seconds, 1)}
    seeds = max((len(runs) for runs in results.values()), default=0)
    sample = {"seeds": seeds, "episodes": episodes, "learning_rate": learning_rate,
              "environment": "Gymnasium CartPole-v1"}
    return make_record("cartpole", figures, sample)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per baseline (default 5)")
    parser.add_argument("--episodes", type=int, default=1000,
                        help="give up after this many episodes (default 1000)")
    parser.add_argument("--learning-rate", type=float, default=cartpole_config({}).learning_rate)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--record", default=None, help="append a record to this file")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    base = replace(cartpole_config({}), episodes=args.episodes, stop_at_target=True,
                   learning_rate=args.learning_rate)
    results: dict[str, list] = {}
    started = time.perf_counter()
    for baseline in ("none", "value"):
        runs = results.setdefault(baseline, [])
        for seed in range(args.seeds):
            result, _ = train_cartpole(replace(base, baseline=baseline, seed=seed))
            runs.append({"seed": seed, "episodes_to_200": result.episodes_to_target,
                         "seconds": round(result.seconds, 1)})
            if not args.json:
                reached = result.episodes_to_target
                print(f"baseline {baseline:5}  seed {seed}  "
                      + (f"first 200-step episode: {reached}" if reached
                         else f"none in {args.episodes} episodes")
                      + f"  ({result.seconds:.0f} s)", file=sys.stderr, flush=True)
    if args.record:
        try:
            write_record(args.record, cartpole_record(results, args.episodes,
                                                      args.learning_rate,
                                                      time.perf_counter() - started))
        except UserError as error:
            print(f"pg_cartpole: {error}", file=sys.stderr)
            return 2
    summary = {}
    for baseline, runs in results.items():
        reached = [r["episodes_to_200"] for r in runs if r["episodes_to_200"] is not None]
        summary[baseline] = {
            "runs": runs, "reached": len(reached), "of": len(runs),
            "median": statistics.median(reached) if reached else None,
            "min": min(reached, default=None), "max": max(reached, default=None)}
    if args.json:
        print(json.dumps({"episodes_cap": args.episodes, "learning_rate": args.learning_rate,
                          "summary": summary,
                          "seconds": round(time.perf_counter() - started, 1)}))
        return 0
    for baseline, row in summary.items():
        print(f"baseline {baseline}: reached 200 steps in {row['reached']}/{row['of']} seeds; "
              f"episodes to 200: median {row['median']}, range {row['min']}-{row['max']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
