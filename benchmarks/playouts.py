"""Random-playout speed of the compiled rules, in moves per second on one core.

    python benchmarks/playouts.py [--games N] [--repeats R]

Each game is played from the empty board to the end by uniformly random legal moves, entirely
in compiled code (legal mask, random choice, apply, win test each move). The first call
(compile or cache load) is excluded; the best of R repeats is reported.
"""

from __future__ import annotations

import argparse
import json
import time

from zeroplay.games import GAMES
from zeroplay.search.rollout import playout_many


def measure(game, num_games: int, repeats: int) -> dict:
    playout_many(game.game_id, game.num_actions, 10, 1)  # compile / load the cache
    best = None
    for repeat in range(repeats):
        start = time.perf_counter()
        moves, _ = playout_many(game.game_id, game.num_actions, num_games, 1234 + repeat)
        rate = moves / (time.perf_counter() - start)
        best = rate if best is None else max(best, rate)
    return {"game": game.name, "games": num_games, "moves_per_game": moves / num_games,
            "moves_per_second": best}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--games", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    for game in GAMES.values():
        row = measure(game, args.games, args.repeats)
        if args.json:
            print(json.dumps(row))
        else:
            print(f"{row['game']:>10}: {row['moves_per_second'] / 1e6:6.1f} M moves/s "
                  f"({row['moves_per_game']:.2f} moves a game, {args.games} games)")


if __name__ == "__main__":
    main()
