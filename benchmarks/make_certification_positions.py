"""Build the Connect Four certification sets (``zeroplay/data/certify/*.tsv``): fresh
positions in the six categories of Pascal Pons' test sets, labelled by the project's own
exact solver, that no tuning has seen.

Pons' sets sort positions on two axes (his blog, "Test Protocol"): the stage, by moves
played (begin <= 14, middle 15-28, end > 28), and the difficulty, by moves left until the
end under perfect play (easy <= 14, medium 15-28, hard >= 29, as his files have them: the
bounds "< 14" and "14-27" would misfile 264 of them). This script plays uniformly random
games, cuts each at a ply drawn from the ply histogram of the Pons set it is filling (read
from ``--pons``, so the stages look alike), and keeps the position when it is new (neither
its board nor the board's mirror image, reached by any move order, is in any of Pons' six
sets or already kept), nobody has won, the side to move cannot win at once (as in Pons'
sets), the solver proves every move's exact score within ``--seconds``, and some legal move
loses the best outcome (a mistake is possible: the only positions a mistake rate counts).
Its exact score then says which set it belongs to; a position lands in the set its score
gives, not the one it was drawn for.

Rows are written as they are found (appended and flushed), so an interrupted run loses
nothing and a second run goes on filling the sets. The files have the format of Pons'
labels (``moves score scores best_outcome``, exact scores in his convention).

    python benchmarks/make_certification_positions.py --pons ../shared/benchmarks/connect4-pons \\
        [--per-set 200] [--seconds 30] [--sets Test_L1_R3,...] [--seed 0]

Bias to know: candidates the solver cannot prove within ``--seconds`` are skipped, which
leans Begin-Hard towards positions the solver finds easier (the counts are printed at the
end and belong in the results).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from zeroplay.evaluate.mistakes import LABEL_HEADER
from zeroplay.games import CONNECT4
from zeroplay.games.connect4 import PONS_SETS
from zeroplay.games.connect4_solver import Connect4Solver, label_row

OUT = Path(__file__).resolve().parents[1] / "zeroplay" / "data" / "certify"
HEADER = "\t".join(LABEL_HEADER) + "\n"
CELLS = 42


def pons_category(plies: int, score: int) -> str:
    """The Pons set (``Test_Lx_Ry``) of a position ``plies`` moves in with exact ``score``
    for the side to move."""
    stage = 1 if plies <= 14 else 2 if plies <= 28 else 3
    if score == 0:
        end = CELLS
    else:
        # The winner completes four with its (22 - |score|)-th stone.
        stones = 22 - abs(score)
        mover_wins = score > 0
        first_player_wins = mover_wins == (plies % 2 == 0)
        end = 2 * stones - 1 if first_player_wins else 2 * stones
    # Bounds as Pons' files have them (every one of their 6,000 positions agrees): easy
    # <= 14 moves left, medium 15-28, hard >= 29.
    left = end - plies
    difficulty = 1 if left <= 14 else 2 if left <= 28 else 3
    return f"Test_L{stage}_R{difficulty}"


def mirrored(moves: str) -> str:
    return "".join(str(8 - int(c)) for c in moves)


def position_keys(moves: str) -> tuple[bytes, bytes]:
    """The position's board and its mirror image's, whatever the move order."""
    return tuple(CONNECT4.play_sequence(m)[0].tobytes() for m in (moves, mirrored(moves)))


def read_pons(folder: Path) -> tuple[set[str], dict[str, np.ndarray]]:
    """Every position of Pons' six raw files, and each set's ply histogram (weights)."""
    seen: set[str] = set()
    histograms: dict[str, np.ndarray] = {}
    for name in PONS_SETS:
        path = folder / name
        if not path.is_file():
            raise SystemExit(f"--pons {folder}: no file {name} there")
        lengths = np.zeros(CELLS + 1)
        for line in path.read_text().split("\n"):
            if line.strip():
                moves = line.split()[0]
                seen.add(moves)
                lengths[len(moves)] += 1
        histograms[name] = lengths / lengths.sum()
    return seen, histograms


def wins_at_once(state: np.ndarray) -> bool:
    mover = CONNECT4.to_move(state)
    for action in CONNECT4.legal_actions(state):
        after = CONNECT4.apply(state, action)
        if CONNECT4.is_terminal(after) and CONNECT4.winner(after) == mover:
            return True
    return False


def existing_rows(path: Path) -> list[str]:
    if not path.is_file():
        return []
    return [line.split("\t")[0] for line in path.read_text().split("\n")[1:] if line.strip()]


def append_row(path: Path, row: str) -> None:
    new = not path.is_file()
    with path.open("a") as out:
        if new:
            out.write(HEADER)
        out.write(row + "\n")
        out.flush()
        os.fsync(out.fileno())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pons", type=Path, required=True,
                        help="folder of Pons' raw test files (Test_L1_R1 ...)")
    parser.add_argument("--per-set", type=int, default=200)
    parser.add_argument("--sets", default=",".join(PONS_SETS),
                        help="which of the six sets to fill (comma-separated)")
    parser.add_argument("--seconds", type=float, default=30.0,
                        help="the solver's limit per candidate position")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    wanted = [s for s in args.sets.split(",") if s]
    if unknown := sorted(set(wanted) - set(PONS_SETS)):
        raise SystemExit(f"--sets: unknown {', '.join(unknown)}; expected {', '.join(PONS_SETS)}")

    pons_seen, histograms = read_pons(args.pons)
    args.out.mkdir(parents=True, exist_ok=True)
    kept = {name: existing_rows(args.out / f"{name}.tsv") for name in PONS_SETS}
    seen = {key for m in pons_seen | {m for rows in kept.values() for m in rows}
            for key in position_keys(m)}
    rng = np.random.default_rng([args.seed, sum(len(r) for r in kept.values())])
    solver = Connect4Solver(table_bits=26)
    counts = {"candidates": 0, "timeouts": 0, "no_mistake_possible": 0, "set_full": 0}
    started = time.perf_counter()

    def report(end: str = "") -> None:
        filled = " ".join(f"{n[5:]} {len(kept[n])}" for n in wanted)
        print(f"\r{filled} | {counts['candidates']} solved, {counts['timeouts']} out of time, "
              f"{time.perf_counter() - started:.0f} s", end=end, file=sys.stderr, flush=True)

    while True:
        open_sets = [n for n in wanted if len(kept[n]) < args.per_set]
        if not open_sets:
            break
        target = min(open_sets, key=lambda n: len(kept[n]))
        plies = int(rng.choice(CELLS + 1, p=histograms[target]))
        state, moves = CONNECT4.initial_state(), ""
        for _ in range(plies):
            if CONNECT4.is_terminal(state):
                break
            action = int(rng.choice(CONNECT4.legal_actions(state)))
            moves += str(action + 1)
            state = CONNECT4.apply(state, action)
        if len(moves) != plies or CONNECT4.is_terminal(state) or wins_at_once(state):
            continue
        keys = position_keys(moves)
        if keys[0] in seen or keys[1] in seen:
            continue
        seen.update(keys)
        scores, exact = solver.solve(state, seconds=args.seconds, weak=False)
        if not exact:
            counts["timeouts"] += 1
            continue
        counts["candidates"] += 1
        row, score, mistake_possible = label_row(moves, scores)
        category = pons_category(plies, score)
        if not mistake_possible:
            counts["no_mistake_possible"] += 1
        elif category not in wanted or len(kept[category]) >= args.per_set:
            counts["set_full"] += 1
        else:
            kept[category].append(moves)
            append_row(args.out / f"{category}.tsv", row)
        report()
    report(end="\n")
    print(f"done: {counts} in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
