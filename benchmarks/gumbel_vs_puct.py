"""Gumbel root search against PUCT with the same network (Connect Four, network alone).

    python benchmarks/gumbel_vs_puct.py [--checkpoint checkpoints/connect4.pt] [--games 200]
        [--pairings 32:32,64:200] [--rollout-weight 0] [--seed 0] [--opening-moves N] [--json]
        [--record docs/results/gumbel_vs_puct.json --label NETWORK]

Each pairing ``G:P`` plays Gumbel at G simulations a move (agent A) against PUCT at P
(agent B): ``--games`` games, colours alternating, each colour-swapped pair from its own
random opening (``zeroplay.play.arena.play_match``). Scores are Gumbel's (W-D-L). Openings are
2 moves, or the fewest above that with one for every pair (3 for 200 games: Connect Four has
only 49 of 2 moves, and both agents are deterministic, so repeated openings repeat games).
Run from the repository root with it first on the path (``PYTHONPATH=.``) when another copy
of zeroplay is installed. ``--record PATH`` appends the matches as a record
(docs/results/README.md), a row each in docs/RESULTS.md's Gumbel table.

Measured 2026-12-15 (2-move openings; Gumbel then sampled its move, so a repeated opening
need not have repeated a game) on a 2-core CPU VM shared with other jobs (times drift with
the load), the shipped checkpoint, network alone, Gumbel's defaults (m = 16, c_visit 50,
c_scale 0.1):

| Gumbel | PUCT | games | Q for sigma | Gumbel W-D-L | score | Elo | seconds |
|---|---|---|---|---|---|---|---|
| 32 | 32 | 200 | raw [-1, 1] | 58-34-108 | 0.375 | -89 | 319 |
| 32 | 32 | 200 | min-max [0, 1] (``--rescale``) | 77-31-92 | 0.463 | -26 | 484 |
| 64 | 200 | 100 | raw [-1, 1] | 20-13-67 | 0.265 | -177 | 475 |

Raw values leave sigma small next to this network's sharp priors (its policy puts 0.98 on the
centre column of the empty board), so the search mostly follows prior + Gumbel noise; mctx's
rescaling recovers most of the gap at 32 simulations. The final move is Gumbel-sampled, not
the argmax, which also costs something in a match against a deterministic PUCT.
"""

from __future__ import annotations

import argparse
import json
import time

from zeroplay.evaluate.records import make_record, write_record
from zeroplay.games import CONNECT4
from zeroplay.play.agents import make_agent
from zeroplay.play.arena import MatchResult, describe_repeats, opening_moves_for, play_match
from zeroplay.util.errors import UserError


def match(checkpoint: str, gumbel_sims: int, puct_sims: int, games: int,
          rollout_weight: float, seed: int, rescale: bool = False,
          opening_moves: int = 2) -> tuple[MatchResult, float]:
    """Gumbel at ``gumbel_sims`` against PUCT at ``puct_sims``; the result and seconds."""
    gumbel = make_agent(checkpoint, CONNECT4, seed=seed, simulations=gumbel_sims,
                        rollout_weight=rollout_weight, search="gumbel")
    if rescale:
        gumbel.config = gumbel.config.with_(rescale_values=True)
        gumbel.searcher = None
        gumbel.reset(1)
    puct = make_agent(checkpoint, CONNECT4, seed=seed + 1, simulations=puct_sims,
                      rollout_weight=rollout_weight, search="puct")
    start = time.perf_counter()
    result = play_match(CONNECT4, gumbel, puct, games, opening_plies=opening_moves, seed=seed)
    return result, time.perf_counter() - start


def gumbel_record(rows: list[dict], label: str, games: int, seed: int) -> dict:
    """The record of a run's pairings: each match's W-D-L and its independent games (the
    table computes score, Elo and interval from them)."""
    keys = ("gumbel_sims", "puct_sims", "wins", "draws", "losses", "distinct_games",
            "independent_games", "seconds")
    matches = [{**{key: row[key] for key in keys},
                **({"setting": "values rescaled to [0, 1]"} if row["rescale"] else {})}
               for row in rows]
    sample = {"games": games, "seed": seed,
              "opening_moves": rows[0]["opening_moves"] if rows else None}
    return make_record("gumbel-vs-puct", {"matches": matches}, sample, label=label)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="checkpoints/connect4.pt")
    parser.add_argument("--games", type=int, default=200)
    parser.add_argument("--pairings", default="32:32,64:200",
                        help="comma-separated GUMBEL_SIMS:PUCT_SIMS")
    parser.add_argument("--rollout-weight", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rescale", action="store_true",
                        help="Gumbel: min-max rescale Q to [0, 1] (mctx's default)")
    parser.add_argument("--opening-moves", type=int, default=None,
                        help="random moves before each pair (default: 2, or enough for a "
                             "distinct opening per pair)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--record", default=None,
                        help="append the matches as a record to this file")
    parser.add_argument("--label", default=None,
                        help="the record's network name (default: the checkpoint)")
    args = parser.parse_args()
    plies = args.opening_moves
    if plies is None:
        plies = opening_moves_for(CONNECT4, (args.games + 1) // 2, 1) or 2
    rows = []
    for pairing in args.pairings.split(","):
        g, p = (int(x) for x in pairing.split(":"))
        result, seconds = match(args.checkpoint, g, p, args.games, args.rollout_weight,
                                args.seed, args.rescale, plies)
        row = {"gumbel_sims": g, "puct_sims": p, "rescale": args.rescale, "opening_moves": plies,
               "seconds": round(seconds, 1),
               **result.as_dict()}
        rows.append(row)
        if not args.json:
            elo = "n/a" if result.elo is None else f"{result.elo:+.0f}"
            print(f"gumbel {g} vs puct {p}: {result.wins}-{result.draws}-{result.losses} "
                  f"(score {result.score:.3f}, Elo {elo}; {plies}-move openings, "
                  f"{describe_repeats(result)}) in {seconds:.0f} s", flush=True)
    if args.json:
        print(json.dumps(rows))
    if args.record:
        try:
            write_record(args.record, gumbel_record(rows, args.label or args.checkpoint,
                                                    args.games, args.seed))
        except UserError as error:
            raise SystemExit(str(error)) from None


if __name__ == "__main__":
    main()
