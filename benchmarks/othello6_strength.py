"""How strong an Othello 6x6 agent is: matches against the classical opponent, and its
late-game mistake rate against the endgame solver.

    python benchmarks/othello6_strength.py AGENT [--games 200] [--opening-moves 4]
        [--opponents classical:2,classical:4] [--sims N] [--seed S]
        [--record docs/results/othello6_strength.json [--label TEXT]]

Matches: ``--games`` games against each opponent, colours alternating, each colour-swapped
pair from its own random opening of ``--opening-moves`` moves (``zeroplay arena``'s rules;
games repeated move for move count once in the interval). Mistakes: the agent's move in
every position of the two shipped late-game sets, the default set
(``zeroplay/data/othello6_positions.tsv``, 300 positions, which training runs log) and the
certification set (``--range certify``, 600 positions no run or tuning has seen), each
position with 10-16 empty cells and some move that loses the best outcome; a mistake is a
move that does. Rates are split by empty cells. ``--record PATH`` appends the figures as a
record (docs/results/README.md) to PATH.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from zeroplay.evaluate.mistakes import PositionSet, evaluate_agent, load_positions, range_positions
from zeroplay.evaluate.records import experiment_of, make_record, write_record
from zeroplay.games import get_game
from zeroplay.play.agents import make_agent
from zeroplay.play.arena import play_match

GAME = get_game("othello6")
CELLS = GAME.board_shape[0] * GAME.board_shape[1]
EMPTIES_BINS = ((10, 12), (13, 14), (15, 16))


def mistakes_by_empties(agent, positions: PositionSet) -> dict:
    """The agent's mistakes among ``positions`` (all mistake-possible), overall and by
    empty cells."""
    evaluation = evaluate_agent(agent, positions)
    empties = CELLS - positions.stones
    counted = {"positions": len(positions), "mistakes": int(evaluation.mistakes.sum())}
    for low, high in EMPTIES_BINS:
        inside = (empties >= low) & (empties <= high)
        counted[f"{low}-{high}"] = {"positions": int(inside.sum()),
                                    "mistakes": int(evaluation.mistakes[inside].sum())}
    return counted


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("agent", help="an agent spelling, e.g. checkpoints/othello6.pt")
    parser.add_argument("--games", type=int, default=200, help="games against each opponent")
    parser.add_argument("--opening-moves", type=int, default=4)
    parser.add_argument("--opponents", default="classical:2,classical:4")
    parser.add_argument("--sims", type=int, default=None,
                        help="the agent's simulations a move (default: the game's, 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-mistakes", action="store_true", help="matches only")
    parser.add_argument("--record", type=Path, default=None)
    parser.add_argument("--label", default=None)
    args = parser.parse_args()

    def agent():
        return make_agent(args.agent, GAME, seed=args.seed, simulations=args.sims)

    figures: dict = {"agent": args.agent, "sims": args.sims, "matches": {}, "mistakes": {}}
    for opponent in filter(None, args.opponents.split(",")):
        started = time.perf_counter()
        result = play_match(GAME, agent(), make_agent(opponent, GAME, seed=args.seed + 1),
                            args.games, opening_plies=args.opening_moves, seed=args.seed)
        found = result.as_dict()
        figures["matches"][opponent] = {key: found[key] for key in
                                        ("wins", "draws", "losses", "independent_games",
                                         "distinct_openings")}
        print(json.dumps({opponent: found, "seconds": round(time.perf_counter() - started)}),
              flush=True)
    if not args.no_mistakes:
        sets = {"default": load_positions(GAME), "certify": range_positions(GAME, "certify")}
        for name, positions in sets.items():
            figures["mistakes"][name] = mistakes_by_empties(agent(), positions)
            print(json.dumps({name: figures["mistakes"][name]}), flush=True)
    if args.record:
        sample = {"games_per_opponent": args.games, "seed": args.seed,
                  "openings": f"{args.opening_moves}-move random, colours alternating",
                  "positions": sum(item["positions"] for item in figures["mistakes"].values()),
                  "interval": "Wilson 95%"}
        label = args.label or args.agent
        write_record(args.record, make_record(experiment_of(args.record), figures, sample,
                                              label=label))
        print(f"recorded in {args.record}")


if __name__ == "__main__":
    main()
