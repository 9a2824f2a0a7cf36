"""How close a tic-tac-toe checkpoint is to perfect play.

    python benchmarks/tictactoe_perfect.py CHECKPOINT [--games 200] [--sims N]

1. The raw policy (no search) on every reachable non-terminal position: the share where its
   most probable move is optimal (exact minimax; ``zeroplay.evaluate.mistakes``, as ``zeroplay
   eval``). In tic-tac-toe a move is optimal iff it keeps the outcome (values are -1, 0, 1).
2. An arena of the checkpoint (with search) against ``perfect``, both colours.
"""

from __future__ import annotations

import argparse
import json

from zeroplay.evaluate.mistakes import evaluate_agent, solved_positions
from zeroplay.games import TICTACTOE as GAME
from zeroplay.play.agents import make_agent, network_agent
from zeroplay.play.arena import play_match


def policy_accuracy(checkpoint: str) -> tuple[int, int]:
    """Positions where the raw policy's move is optimal, and all positions (the same count
    as ``zeroplay eval CHECKPOINT --game tictactoe --sims 0``)."""
    agent = network_agent(checkpoint, GAME, simulations=0)
    overall = evaluate_agent(agent, solved_positions(GAME)).overall
    return overall.positions - overall.mistakes, overall.positions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--games", type=int, default=200)
    parser.add_argument("--sims", type=int, default=None)
    args = parser.parse_args()
    good, total = policy_accuracy(args.checkpoint)
    result = play_match(GAME, network_agent(args.checkpoint, GAME, seed=0,
                                            simulations=args.sims),
                        make_agent("perfect", GAME, seed=1), args.games)
    print(json.dumps({"optimal_policy_positions": good, "positions": total,
                      "optimal_share": good / total, "arena_vs_perfect": result.as_dict()}))


if __name__ == "__main__":
    main()
