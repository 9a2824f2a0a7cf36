"""Rebuild the Connect Four position set that ``zeroplay eval`` uses by default
(``zeroplay/data/connect4_positions.tsv``).

Positions come from the project's own games: half of them played by the shipped network's
raw policy with moves sampled from it (the positions a trained engine meets), half by
uniformly random moves (the ones it must still handle). From each game one ply is drawn;
positions already won, where the side to move wins at once (as in Pons' sets), or seen
before are skipped. Each candidate is labelled by the project's solver
(``zeroplay.games.connect4_solver``, win/draw/loss per move, within ``--seconds``; candidates it
cannot prove in time are skipped, which leans the opening stage towards positions the
solver finds easier) and kept only where a mistake is possible (some legal move loses the
best outcome), until each stage (opening: 10 to 14 moves played, middle 15-28, end 29+, as
Pons' L1/L2/L3 but for the earliest openings, which take the solver too long) holds
``--per-stage`` positions.

The file has the TSV format of the Pons labels (``moves score scores best_outcome``) with
outcome signs as scores (1 win, 0 draw, -1 loss, for the side to move), like their
Test_L1_R3 file.

    python benchmarks/make_connect4_positions.py [--per-stage 100] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from zeroplay.evaluate.mistakes import stage_index
from zeroplay.games import CONNECT4
from zeroplay.games.base import STAGES
from zeroplay.games.connect4_solver import Connect4Solver
from zeroplay.play.agents import make_agent

OUT = Path(__file__).resolve().parents[1] / "zeroplay" / "data" / "connect4_positions.tsv"
# Openings are drawn from 10 moves played on: earlier ones take the solver tens of seconds
# each (the 2-core VM managed about 3 a minute from 6 moves on).
OPENING_FROM = 10


def sampled_game(rng: np.random.Generator, policy_agent, by_network: bool) -> list[int]:
    """A whole game's moves: sampled from the raw network's policy, or uniformly."""
    state, moves = CONNECT4.initial_state(), []
    while not CONNECT4.is_terminal(state):
        legal = CONNECT4.legal_mask(state)
        if by_network:
            policy, _ = policy_agent.evaluator.policy_value(CONNECT4, state)
            policy = np.where(legal, policy, 0.0)
            action = int(rng.choice(CONNECT4.num_actions, p=policy / policy.sum()))
        else:
            action = int(rng.choice(np.flatnonzero(legal)))
        moves.append(action)
        state = CONNECT4.apply(state, action)
    return moves


def wins_at_once(state: np.ndarray) -> bool:
    return any(CONNECT4.is_terminal(CONNECT4.apply(state, a)) and
               CONNECT4.winner(CONNECT4.apply(state, a)) == CONNECT4.to_move(state)
               for a in CONNECT4.legal_actions(state))


def label_row(moves: str, signs: np.ndarray, legal: np.ndarray) -> str:
    best = signs[legal].max()
    scores = ",".join(str(int(signs[a])) if legal[a] else "x" for a in range(len(legal)))
    keeps = "".join(str(a + 1) for a in range(len(legal)) if legal[a] and signs[a] == best)
    return f"{moves}\t{int(best)}\t{scores}\t{keeps}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-stage", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=20.0,
                        help="the solver's limit per candidate position")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    network = make_agent(None, CONNECT4, seed=args.seed, simulations=0)
    solver = Connect4Solver()
    kept: list[list[str]] = [[] for _ in STAGES]
    seen: set[str] = set()
    tried = timeouts = 0
    started = time.perf_counter()
    games = 0
    while min(len(k) for k in kept) < args.per_stage:
        game_moves = sampled_game(rng, network, by_network=games % 2 == 0)
        games += 1
        # A ply in the stage that is furthest from full, so the stages fill evenly.
        stage = int(np.argmin([len(k) for k in kept]))
        low, high = ((OPENING_FROM, 14), (15, 28), (29, len(game_moves) - 1))[stage]
        if high >= len(game_moves) or low > min(high, len(game_moves) - 1):
            continue
        ply = int(rng.integers(low, min(high, len(game_moves) - 1) + 1))
        moves = "".join(str(a + 1) for a in game_moves[:ply])
        state, _ = CONNECT4.play_sequence(moves)
        if moves in seen or CONNECT4.is_terminal(state) or wins_at_once(state):
            continue
        seen.add(moves)
        tried += 1
        signs, exact = solver.solve(state, seconds=args.seconds, weak=True)
        if not exact:
            timeouts += 1
            continue
        legal = CONNECT4.legal_mask(state)
        signs = signs.astype(np.int64)
        if (signs[legal] == signs[legal].max()).all():
            continue  # no move can be a mistake here
        assert stage_index(CONNECT4, ply) == stage
        kept[stage].append(label_row(moves, signs, legal))
        done = sum(len(k) for k in kept)
        print(f"\r{done}/{3 * args.per_stage} positions ({tried} solved, {timeouts} out of "
              f"time, {time.perf_counter() - started:.0f} s)", end="", file=sys.stderr)
    print(file=sys.stderr)
    rows = [row for stage_rows in kept for row in stage_rows[:args.per_stage]]
    order = rng.permutation(len(rows))  # mixed stages: any first N is a fair sample
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("moves\tscore\tscores\tbest_outcome\n"
                        + "".join(rows[i] + "\n" for i in order))
    print(f"wrote {len(rows)} positions to {args.out} from {games} games ({tried} solved, "
          f"{timeouts} out of time) in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
