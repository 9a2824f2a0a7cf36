"""Rebuild the late-game Othello 6x6 position set that ``zeroplay eval --game othello6`` uses
by default (``zeroplay/data/othello6_positions.tsv``).

Each position comes from one seeded game: ``--random-moves`` uniformly random moves, then the
classical opponent (``classical:--depth``) for both sides; one position with 10 to 16 empty
cells is drawn from it (all in the "end" stage, where the solver is exact). Boards seen
before, and those where no move loses the best outcome (nothing to get wrong), are skipped.
Each kept position is labelled by the endgame solver (``zeroplay.games.othello6_solver``):
every legal move's exact final disc difference for the side to move. The file has eval's TSV
format (``moves score scores best_outcome``; ``x`` marks illegal moves, the pass included
where a placement is legal).

    python benchmarks/make_othello6_positions.py [--positions 300] [--seed 0]
        [--random-moves 6] [--depth 2] [--out FILE] [--exclude FILE ...]

``--exclude`` leaves out the positions of other label files, so that a second set (the
certification set, ``zeroplay/data/othello6_certify/``) shares none with the first:

    python benchmarks/make_othello6_positions.py --positions 600 --seed 1 --random-moves 8 \
        --depth 3 --exclude zeroplay/data/othello6_positions.tsv \
        --out zeroplay/data/othello6_certify/othello6_certify.tsv
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from zeroplay.games import get_game
from zeroplay.games.othello6_classical import classical_move
from zeroplay.games.othello6_solver import OthelloSolver

OUT = Path(__file__).resolve().parents[1] / "zeroplay" / "data" / "othello6_positions.tsv"
GAME = get_game("othello6")
MIN_EMPTIES, MAX_EMPTIES = 10, 16


def empties(state: np.ndarray) -> int:
    return 36 - GAME.stones(state)


def one_game(rng: np.random.Generator, random_moves: int, depth: int) -> list[int]:
    """A game's actions: random moves, then the classical opponent on both sides."""
    state, actions = GAME.initial_state(), []
    while not GAME.is_terminal(state):
        if len(actions) < random_moves:
            action = int(rng.choice(GAME.legal_actions(state)))
        else:
            action = int(classical_move(state, depth, int(rng.integers(2**62))))
        state = GAME.apply(state, action)
        actions.append(action)
    return actions


def board_key(moves: str) -> bytes:
    """The position a move sequence reaches, as bytes (its board and side to move)."""
    return GAME.play_sequence(moves)[0].tobytes()


def label_row(solver: OthelloSolver, actions: list[int]) -> str | None:
    """The position's TSV row, or None where no move loses the best outcome."""
    state, _ = GAME.play_sequence(GAME.format_sequence(actions))
    legal = GAME.legal_mask(state)
    scores = solver.move_scores(state).astype(np.int64)
    signs = np.sign(scores[legal])
    if (signs == signs.max()).all():
        return None
    best = int(scores[legal].max())
    keeps = [a for a in np.flatnonzero(legal) if np.sign(scores[a]) == np.sign(best)]
    listed = ",".join(str(int(scores[a])) if legal[a] else "x" for a in range(GAME.num_actions))
    return (f"{GAME.format_sequence(actions)}\t{best}\t{listed}\t"
            f"{GAME.format_sequence([int(a) for a in keeps])}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--positions", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--random-moves", type=int, default=6)
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--exclude", type=Path, nargs="*", default=[],
                        help="label files whose positions the new set leaves out")
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    solver = OthelloSolver(table_bits=22)
    rows: list[str] = []
    # Positions by their board (a position reached by two move orders counts once).
    seen = {board_key(line.split("\t")[0]) for path in args.exclude
            for line in path.read_text().splitlines()[1:]}
    started, games = time.perf_counter(), 0
    while len(rows) < args.positions:
        actions = one_game(rng, args.random_moves, args.depth)
        games += 1
        state, plies = GAME.initial_state(), []
        for ply, action in enumerate(actions):  # the plies whose position is late enough
            if MIN_EMPTIES <= empties(state) <= MAX_EMPTIES and not GAME.is_terminal(state):
                plies.append(ply)
            state = GAME.apply(state, action)
        if not plies:
            continue
        prefix = actions[:int(rng.choice(plies))]
        key = board_key(GAME.format_sequence(prefix))
        if key in seen:
            continue
        seen.add(key)
        row = label_row(solver, prefix)
        if row is not None:
            rows.append(row)
    args.out.write_text("moves\tscore\tscores\tbest_outcome\n" + "".join(r + "\n" for r in rows))
    print(f"{len(rows)} positions from {games} games in {time.perf_counter() - started:.0f} s "
          f"-> {args.out}")


if __name__ == "__main__":
    main()
