"""Label Pascal Pons' raw Connect Four test sets with the project's solver, in the TSV format
``zeroplay eval --positions`` and ``benchmarks/connect4_strength.py --pons`` read.

Pons publishes six files of 1,000 positions (``Test_L3_R1`` ... ``Test_L1_R3``, one
``moves score`` line each) with his blog's test protocol (http://blog.gamesolver.org,
"Solving Connect 4", part 2 "Test Protocol"). This writes, for each file given,
``OUT/labels/<name>.tsv``: ``moves score scores best_outcome`` with every column's exact
score from ``zeroplay.games.connect4_solver`` (checked against the file's own score), so that
``--pons OUT`` or ``--positions OUT/labels`` finds them. Rows are appended as they are
solved, and a second run goes on where the first stopped.

    python benchmarks/label_pons_sets.py RAW_DIR OUT [--sets Test_L3_R1,...] [--limit N]

Time: the end and middle sets take seconds to minutes; Begin-Hard (``Test_L1_R3``) takes
seconds to minutes a position on 2 cores (hours for the file).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from zeroplay.evaluate.mistakes import LABEL_HEADER
from zeroplay.games import CONNECT4
from zeroplay.games.connect4 import PONS_SETS
from zeroplay.games.connect4_solver import Connect4Solver, label_row


def label_file(solver: Connect4Solver, raw: Path, out: Path, limit: int | None) -> int:
    """Append the labels of ``raw``'s positions not yet in ``out``; the rows written."""
    lines = [line.split() for line in raw.read_text().split("\n") if line.strip()]
    lines = lines[:limit] if limit is not None else lines
    done = max(0, len(out.read_text().split("\n")) - 2) if out.is_file() else 0
    written = 0
    with out.open("a") as sink:
        if done == 0:
            sink.write("\t".join(LABEL_HEADER) + "\n")
        for moves, score in lines[done:]:
            state, _ = CONNECT4.play_sequence(moves)
            row, best, _ = label_row(moves, solver.move_scores(state))
            if best != int(score):
                raise SystemExit(f"{raw.name}: {moves}: the solver says {best}, the file "
                                 f"{score}")
            sink.write(row + "\n")
            sink.flush()
            written += 1
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("raw", type=Path, help="the folder of Pons' raw files")
    parser.add_argument("out", type=Path, help="where labels/ and copies of the raw files go")
    parser.add_argument("--sets", default=",".join(PONS_SETS))
    parser.add_argument("--limit", type=int, default=None, help="only the first N positions")
    args = parser.parse_args(argv)
    (args.out / "labels").mkdir(parents=True, exist_ok=True)
    solver = Connect4Solver()
    for name in filter(None, args.sets.split(",")):
        raw = args.raw / name
        if not raw.is_file():
            raise SystemExit(f"{raw}: no such file (Pons' sets are named {', '.join(PONS_SETS)})")
        if raw.resolve() != (args.out / name).resolve():
            shutil.copyfile(raw, args.out / name)
        started = time.perf_counter()
        written = label_file(solver, raw, args.out / "labels" / f"{name}.tsv", args.limit)
        print(f"{name}: {written} positions labelled in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
