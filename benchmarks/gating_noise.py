"""How much a gating match decides: the promotion rate of a clearly stronger candidate (the
shipped network with twice the simulations of the best it meets) under the gate of the old
Connect Four defaults (30 games, 80 simulations, threshold 0.55).

    python benchmarks/gating_noise.py [--matches 20] [--games 30] [--simulations 80]
        [--threshold 0.55] [--record docs/results/gating_noise.json]

Each match is a gating match as ``zeroplay selfplay`` plays it (``zeroplay.learn.run``'s agents,
colours alternating, 2-move random openings), with its own seed. Run from the repository
root with ``PYTHONPATH=.``. ``--record PATH`` appends the scores as a record
(docs/results/README.md); the figures are in docs/RESULTS.md, "Gating noise".
"""

from __future__ import annotations

import argparse

import numpy as np

from zeroplay.checkpoints import shipped_checkpoint
from zeroplay.evaluate.records import make_record, write_record
from zeroplay.games import CONNECT4
from zeroplay.learn.run import gating_agent
from zeroplay.net.checkpoint import load_checkpoint
from zeroplay.play.arena import play_match
from zeroplay.util.errors import UserError


def promotion_rate(candidate_sims: int, best_sims: int, matches: int, games: int,
                   threshold: float) -> tuple[float, list[float]]:
    net, _ = load_checkpoint(shipped_checkpoint("connect4"), CONNECT4)
    scores = []
    for seed in range(matches):
        result = play_match(CONNECT4, gating_agent(CONNECT4, net, candidate_sims, seed),
                            gating_agent(CONNECT4, net, best_sims, seed + 1), games,
                            opening_plies=2, seed=1000 + seed)
        scores.append(result.score)
    return float(np.mean(np.array(scores) >= threshold)), scores


def gating_record(scores: list[float], threshold: float, games: int, candidate_sims: int,
                  best_sims: int) -> dict:
    """The record of a run: every match's score, their mean and how many passed."""
    figures = {"scores": scores, "mean_score": float(np.mean(scores)),
               "passed": int(sum(score >= threshold for score in scores)),
               "threshold": threshold}
    sample = {"matches": len(scores), "games_per_match": games,
              "simulations": f"{candidate_sims} against {best_sims}",
              "openings": "2-move random, colours alternating"}
    label = f"the shipped network at {candidate_sims} simulations against itself at {best_sims}"
    return make_record("gating-noise", figures, sample, label=label)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--matches", type=int, default=20)
    parser.add_argument("--games", type=int, default=30)
    parser.add_argument("--simulations", type=int, default=80)
    parser.add_argument("--threshold", type=float, default=0.55)
    parser.add_argument("--record", default=None, help="append a record to this file")
    args = parser.parse_args()
    # (The same network at equal simulations is no test: its search is deterministic, so
    # each colour-swapped pair of games mirrors and every match scores 0.5.)
    candidate = 2 * args.simulations
    rate, scores = promotion_rate(candidate, args.simulations, args.matches, args.games,
                                  args.threshold)
    print(f"stronger candidate ({candidate} vs {args.simulations} sims): promoted in "
          f"{rate:.0%} of {args.matches} matches of {args.games} games; mean score "
          f"{np.mean(scores):.3f}, spread (sd) {np.std(scores):.3f}", flush=True)
    if args.record:
        try:
            write_record(args.record, gating_record(scores, args.threshold, args.games,
                                                    candidate, args.simulations))
        except UserError as error:
            raise SystemExit(str(error)) from None


if __name__ == "__main__":
    main()
