"""How often a raw policy loses to random: several 200-game matches of each checkpoint's
raw policy (``--sims 0``) against ``random``, colours alternating, one random seed each.

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/pg_vs_random.py RUN/best.pt ...
"""

from __future__ import annotations

import argparse
import sys

from zeroplay.games import get_game
from zeroplay.play.agents import RandomAgent, make_agent
from zeroplay.play.arena import play_match


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--game", default="tictactoe")
    parser.add_argument("--matches", type=int, default=5, help="matches each (default 5)")
    parser.add_argument("--games", type=int, default=200, help="games a match (default 200)")
    args = parser.parse_args(argv)
    game = get_game(args.game)
    for path in args.checkpoints:
        raw = make_agent(path, game, seed=0, simulations=0)
        losses = [play_match(game, raw, RandomAgent(game, 100 + seed), args.games,
                             seed=seed).losses for seed in range(args.matches)]
        print(f"{path}: losses in {args.matches} matches of {args.games} games (random seeds "
              f"100-{99 + args.matches}): {losses}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
