"""How close a tic-tac-toe checkpoint is to perfect play.

    python benchmarks/tictactoe_perfect.py CHECKPOINT [--games 200] [--sims N]

1. The raw policy (no search) on every reachable non-terminal position: the share where its
   most probable move is optimal (exact minimax).
2. An arena of the checkpoint (with search) against ``perfect``, both colours.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from games import TICTACTOE as GAME
from zeroplay.agents import make_agent, network_agent
from zeroplay.arena import play_match
from zeroplay.perfect import Solver


def reachable_positions() -> list[np.ndarray]:
    seen, stack, out = set(), [GAME.initial_state()], []
    while stack:
        state = stack.pop()
        key = tuple(int(x) for x in state[:2])
        if key in seen:
            continue
        seen.add(key)
        if GAME.is_terminal(state):
            continue
        out.append(state)
        stack.extend(GAME.apply(state, a) for a in GAME.legal_actions(state))
    return out


def policy_accuracy(checkpoint: str) -> tuple[int, int]:
    agent = network_agent(checkpoint, GAME, simulations=0)
    solver = Solver(GAME)
    positions = reachable_positions()
    good = sum(agent.analyze(s).best in solver.optimal_actions(s) for s in positions)
    return good, len(positions)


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
