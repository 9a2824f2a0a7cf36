"""The Connect Four solver against Pascal Pons' test sets: agreement and time per position.

    python benchmarks/connect4_solver.py [--pons DIR] [--sets Test_L3_R1,Test_L2_R1,...]
        [--positions N] [--weak] [--table-bits 24] [--modes score,moves]
        [--compare-binary PATH] [--record docs/results/solver_speed.json]

For each set (``labels/<set>.tsv`` under ``--pons``, by default the shared folder next to the
repository) and each of its first N positions:

* ``score``: the position's score, checked against the label's ``score``;
* ``moves``: every column's score (``move_scores``), checked against the label's ``scores``.

Scores are checked value for value (with ``--weak``, sign for sign), except the per-move
labels of ``Test_L1_R3``, which are signs only. Each mode uses one solver for the whole
set, its table kept from one position to the next, as Pons' program does when fed one position
per line. Reported: positions, mismatches (must be 0), and mean/max seconds per position.

``--compare-binary`` times Pons' own solver (built from https://github.com/PascalPons/connect4,
run without an opening book) on the same positions, interleaved with ours: one long-lived
process per mode (``-a`` for ``moves``, ``-w`` with ``--weak``), fed one position at a time
through a pipe; each time includes the pipe round trip (tens of microseconds).
``--record PATH`` appends the timings as a record (docs/results/README.md), a row a set in
docs/RESULTS.md's solver table.

Measured (2026-12-15, 2-core VM shared with another developer's jobs, so absolute times
drift; the interleaving keeps the ratios fair; Pons' solver built with g++ 12 -O3, no book;
table 2**24 entries on both sides). Mean seconds per position, ours / Pons', 0 mismatches
everywhere:

| set | positions | score | ratio | all moves | ratio |
|---|---|---|---|---|---|
| Test_L3_R1 | 1000 | 15 us / 16 us | 0.93 | 26 us / 23 us | 1.13 |
| Test_L2_R1 | 1000 | 88 us / 79 us | 1.12 | 2.3 ms / 1.9 ms | 1.19 |
| Test_L2_R2 | 1000 | 12.1 ms / 11.0 ms | 1.10 | 23.1 ms / 19.7 ms | 1.17 |
| Test_L1_R1 | first 100 | 0.86 ms / 1.05 ms | 0.82 | 2.84 s / 2.45 s | 1.16 |
| Test_L1_R2 | first 50 | 0.32 s / 0.25 s | 1.30 | 0.78 s / 0.59 s | 1.31 |
| Test_L2_R2, --weak | first 100 | 5.3 ms / 4.7 ms | 1.12 | 11.0 ms / 9.5 ms | 1.16 |
| Test_L1_R1, --weak | first 100 (20 for moves) | 5.2 ms / 4.3 ms | 1.22 | 1.57 s / 1.28 s | 1.22 |
| Test_L1_R3, --weak | first 10 | 2.50 s / 2.18 s | 1.15 | 10.9 s / 9.75 s | 1.12 |
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

from zeroplay.evaluate.records import make_record, write_record
from zeroplay.games import CONNECT4
from zeroplay.games.connect4_solver import FULL_COLUMN, Connect4Solver
from zeroplay.util.errors import UserError

DEFAULT_PONS = Path(__file__).resolve().parents[1].parent / "shared/benchmarks/connect4-pons"
SETS = ("Test_L3_R1", "Test_L2_R1", "Test_L2_R2", "Test_L1_R1", "Test_L1_R2", "Test_L1_R3")
SIGNS_ONLY = {"Test_L1_R3"}
MODES = ("score", "moves")
WARM_UP = "2252576253462244111563365343671351441"  # the first End-Easy position: solved at once
Row = tuple[str, int, list[int]]


def read_labels(folder: Path, name: str, limit: int | None) -> list[Row]:
    """(moves, score, per-column scores with FULL_COLUMN for 'x') of a set's first rows."""
    rows = []
    with open(folder / "labels" / f"{name}.tsv") as f:
        next(f)  # header
        for line in f:
            moves, score, scores, _ = line.rstrip("\n").split("\t")
            columns = [FULL_COLUMN if v == "x" else int(v) for v in scores.split(",")]
            rows.append((moves, int(score), columns))
            if limit is not None and len(rows) == limit:
                break
    return rows


class PonsProcess:
    """Pons' solver as a long-lived process answering one position per line."""

    def __init__(self, binary: str, moves_mode: bool, weak: bool):
        args = [str(Path(binary).resolve()), *(["-a"] if moves_mode else []),
                *(["-w"] if weak else [])]
        # No opening book is given; it looks for ./7x6.book, so run it where there is none.
        self.process = subprocess.Popen(
            args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            text=True, bufsize=1, cwd="/",
        )
        self.solve(WARM_UP)  # start-up and table allocation are not timed with a position

    def solve(self, moves: str) -> tuple[list[int], float]:
        """The numbers it prints after the moves, and the seconds until it answered."""
        assert self.process.stdin is not None and self.process.stdout is not None
        started = time.perf_counter()
        self.process.stdin.write(moves + "\n")
        answer = self.process.stdout.readline()
        elapsed = time.perf_counter() - started
        return [int(v) for v in answer.split()[1:]], elapsed

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        self.process.wait()


def agrees(got: int | np.ndarray, label: int | list[int], signs_only: bool) -> bool:
    got_values = np.atleast_1d(np.asarray(got, dtype=np.int64))
    want = np.atleast_1d(np.asarray(label, dtype=np.int64))
    if signs_only:
        full = want == FULL_COLUMN
        return bool(np.array_equal(got_values == FULL_COLUMN, full)
                    and np.array_equal(np.sign(got_values[~full]), np.sign(want[~full])))
    return bool(np.array_equal(got_values, want))


def pons_columns(values: list[int]) -> list[int]:
    """Pons' -a output with his invalid-move marker (-1000) as FULL_COLUMN."""
    return [FULL_COLUMN if v == -1000 else v for v in values]


def run_mode(rows: list[Row], mode: str, signs_only: bool, args: argparse.Namespace) -> dict:
    """Solve every row in ``mode`` (and time Pons' solver on it too, if given)."""
    solver = Connect4Solver(args.table_bits)
    pons = PonsProcess(args.compare_binary, mode == "moves", args.weak) if (
        args.compare_binary) else None
    times, pons_times, nodes, mismatches, pons_mismatches = [], [], [], [], 0
    for moves, score, columns in rows:
        state, _ = CONNECT4.play_sequence(moves)
        label = score if mode == "score" else columns
        started = time.perf_counter()
        got = solver.score(state, args.weak) if mode == "score" else solver.move_scores(
            state, args.weak)
        times.append(time.perf_counter() - started)
        nodes.append(solver.nodes)
        if not agrees(got, label, signs_only):
            mismatches.append(moves)
        if pons is not None:
            answer, elapsed = pons.solve(moves)
            pons_times.append(elapsed)
            pons_got = answer[0] if mode == "score" else pons_columns(answer)
            pons_mismatches += not agrees(pons_got, label, signs_only)
    result = {
        "positions": len(rows),
        "mismatches": len(mismatches),
        "mean_s": float(np.mean(times)),
        "max_s": float(np.max(times)),
        "mean_nodes": float(np.mean(nodes)),
        "first_mismatches": mismatches[:5],
    }
    if pons is not None:
        pons.close()
        result.update(
            pons_mismatches=pons_mismatches,
            pons_mean_s=float(np.mean(pons_times)),
            pons_max_s=float(np.max(pons_times)),
            ratio_of_means=float(np.mean(times) / np.mean(pons_times)),
        )
    return result


def solver_record(results: dict[str, dict[str, dict]], positions: int | None, weak: bool,
                  table_bits: int) -> dict:
    """The record of a run: per set, the mean seconds a position of each mode, ours and (with
    --compare-binary) Pons', their ratio and the mismatches against the labels."""
    rows = []
    for name, modes in results.items():
        score, moves = modes.get("score"), modes.get("moves")
        first = score or moves
        rows.append({
            "set": name, "positions": str(first["positions"]) if positions is None
            else f"first {first['positions']}",
            "score_seconds": None if score is None else [score["mean_s"],
                                                         score.get("pons_mean_s")],
            "score_ratio": None if score is None else score.get("ratio_of_means"),
            "all_moves_seconds": None if moves is None else [moves["mean_s"],
                                                             moves.get("pons_mean_s")],
            "all_moves_ratio": None if moves is None else moves.get("ratio_of_means"),
            "mismatches": sum(mode["mismatches"] + mode.get("pons_mismatches", 0)
                              for mode in modes.values())})
    sample = {"positions_per_set": positions, "weak": weak, "table_bits": table_bits}
    return make_record("solver-speed", {"sets": rows}, sample)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pons", type=Path, default=DEFAULT_PONS,
                        help="folder with Pons' test sets and labels/ (default: %(default)s)")
    parser.add_argument("--sets", default=",".join(SETS[:3]),
                        help=f"comma-separated, from {', '.join(SETS)} (default: %(default)s)")
    parser.add_argument("--positions", type=int, default=None, help="first N of each set")
    parser.add_argument("--weak", action="store_true", help="win/draw/loss only, check signs")
    parser.add_argument("--table-bits", type=int, default=24)
    parser.add_argument("--modes", default=",".join(MODES), help="score, moves or both")
    parser.add_argument("--compare-binary", default=None,
                        help="Pons' c4solver, timed on the same positions")
    parser.add_argument("--record", type=Path, default=None,
                        help="append the timings as a record to this file")
    args = parser.parse_args()
    sets, modes = args.sets.split(","), args.modes.split(",")
    for name in (n for n in sets if n not in SETS):
        parser.error(f"unknown set {name!r}")
    for mode in (m for m in modes if m not in MODES):
        parser.error(f"unknown mode {mode!r}")
    # Compile, or load from numba's cache, before anything is timed.
    warm_up, opening = Connect4Solver(args.table_bits), CONNECT4.play_sequence(WARM_UP)[0]
    warm_up.score(opening)
    warm_up.move_scores(opening)
    results: dict[str, dict[str, dict]] = {}
    for name in sets:
        rows = read_labels(args.pons, name, args.positions)
        for mode in modes:
            # Test_L1_R3's position scores are exact, its per-move labels signs only.
            signs_only = args.weak or (mode == "moves" and name in SIGNS_ONLY)
            result = run_mode(rows, mode, signs_only, args)
            results.setdefault(name, {})[mode] = result
            print(json.dumps({"set": name, "mode": mode, "weak": args.weak, **result}),
                  flush=True)
    if args.record:
        try:
            write_record(args.record, solver_record(results, args.positions, args.weak,
                                                    args.table_bits))
        except UserError as error:
            raise SystemExit(str(error)) from None


if __name__ == "__main__":
    main()
