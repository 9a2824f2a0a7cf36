"""How much slower ``zeroplay`` runs on a busy machine: each case alone, then beside a CPU
hog of one busy process per usable core (issue 33: threads that spin-wait made a shared
machine 20-60x slower; a fair share of the cores would cost about 2x).

    PYTHONPATH=. python benchmarks/busy_machine.py docs/results/busy_machine.json
        [--limit 40] [--iterations 3] [--cases eval,train,train-workers1] [--label TEXT]

The record (docs/results/README.md) is appended to the file's "records", so one file holds
before and after a change.

Cases: ``eval`` (the shipped Connect Four network on the first --limit shipped positions),
``train`` (tic-tac-toe from scratch for --iterations, self-play in the learner's process)
and ``train-workers1`` (the same with ``--workers 1``: a learner and one actor process).
Each is timed quiet, then beside the hog; the record has, per case and condition, the wall
and user CPU seconds of the command (its finished child processes included) and the ratio
busy/quiet. Run from the repository root with nothing else heavy running; the record also
holds the machine (the CPU model, cores, usable cores), the commit, the date and the commands.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from zeroplay.evaluate.records import THREAD_VARIABLES, make_record, write_record

CASES = ("eval", "train", "train-workers1")


def case_command(case: str, args: argparse.Namespace, folder: Path) -> list[str]:
    base = [sys.executable, "-m", "zeroplay"]
    if case == "eval":
        return [*base, "eval", "checkpoints/connect4.pt", "--game", "connect4", "--limit",
                str(args.limit)]
    command = [*base, "selfplay", "--game", "tictactoe", "--run", str(folder), "--quiet",
               "--iterations", str(args.iterations)]
    return command + (["--workers", "1"] if case == "train-workers1" else [])


def timed(command: list[str]) -> dict:
    """Wall and CPU seconds of one command; its reaped children are in its rusage."""
    started = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - started
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode:
        raise SystemExit(f"{' '.join(command)} failed (exit status {process.returncode})")
    return {"wall_seconds": round(wall, 2), "user_seconds": round(usage.ru_utime, 2),
            "system_seconds": round(usage.ru_stime, 2)}


def start_hog(cores: int) -> list[subprocess.Popen]:
    spin = "while True: pass"
    return [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(cores)]


def stop_hog(hog: list[subprocess.Popen]) -> None:
    for process in hog:
        process.kill()
        process.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the JSON record to write")
    parser.add_argument("--limit", type=int, default=40, help="eval's positions (default 40)")
    parser.add_argument("--iterations", type=int, default=3,
                        help="training iterations (default 3)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated: %(default)s")
    parser.add_argument("--label", default="", help="a note kept in the record")
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0))
    record = make_record(
        "busy-machine", figures={"cases": {}},
        sample={"runs_per_condition": 1,
                "hog": f"{cores} busy Python processes (one per usable core)"},
        label=args.label,
        # kept even when empty: the record says no thread setting was in force
        environment={name: os.environ[name] for name in THREAD_VARIABLES if name in os.environ})
    cases = args.cases.split(",")
    for case in cases:
        if case not in CASES:
            raise SystemExit(f"unknown case {case!r}; cases: {', '.join(CASES)}")
    # Untimed: numba compiles (and caches) the search on first use in a fresh checkout.
    with tempfile.TemporaryDirectory() as scratch:
        warm = argparse.Namespace(limit=2, iterations=1)
        for case in ("eval", "train"):
            timed(case_command(case, warm, Path(scratch) / case))
    for case in cases:
        results = {}
        for condition in ("quiet", "busy"):
            with tempfile.TemporaryDirectory() as scratch:
                command = case_command(case, args, Path(scratch) / "run")
                hog = start_hog(cores) if condition == "busy" else []
                try:
                    results[condition] = timed(command)
                finally:
                    stop_hog(hog)
            print(case, condition, results[condition], flush=True)
        results["ratio"] = round(results["busy"]["wall_seconds"]
                                 / results["quiet"]["wall_seconds"], 2)
        results["command"] = " ".join(case_command(case, args, Path("RUN"))[1:])
        record["figures"]["cases"][case] = results
    # The file keeps every run (e.g. before and after a change), newest last.
    write_record(args.out, record)
    print(json.dumps(record["figures"]["cases"], indent=2))


if __name__ == "__main__":
    main()
