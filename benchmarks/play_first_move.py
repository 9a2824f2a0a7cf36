"""How long ``zeroplay play`` makes a player wait for its first move, on a first start (numba
compiles the search) and on a second start (it should load the compiled search from the
cache), issue 33 item 2.

    PYTHONPATH=. python benchmarks/play_first_move.py docs/results/play_first_move.json
        [--game connect4] [--move 4] [--think 0,10] [--label TEXT]

For each --think value, a fresh numba cache folder (NUMBA_CACHE_DIR) is made and ``play``
(the shipped network) is started twice in it, its standard error on a pseudo-terminal (as a
player's is, so that the "compiling" notice shows when it is printed). Each start records
the seconds from launch to the first prompt, and from the move (--move, typed --think
seconds after the prompt appeared: a player thinking) to the engine's answer; that second
figure is the wait a player sees. The record is appended to the record file (the schema of
docs/results/README.md), with the machine, the commit and the command. Run from the
repository root with nothing else heavy running.
"""

from __future__ import annotations

import argparse
import json
import os
import pty
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from zeroplay.evaluate.records import make_record, write_record

NOTICE = "compiling the search engine"


class Output:
    """A stream read in a thread, so the caller can wait for a text to appear."""

    def __init__(self, fd: int):
        self.fd = fd
        self.text = ""
        self.ended = False
        self.changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while True:
            try:
                chunk = os.read(self.fd, 4096)
            except OSError:  # a pseudo-terminal whose other end closed
                chunk = b""
            with self.changed:
                self.text += chunk.decode(errors="replace")
                self.ended = not chunk
                self.changed.notify_all()
            if not chunk:
                return

    def wait_for(self, text: str, timeout: float = 600.0) -> float:
        """Block until ``text`` has been read; the ``perf_counter`` time it was seen."""
        deadline = time.perf_counter() + timeout
        with self.changed:
            while text not in self.text:
                if time.perf_counter() > deadline:
                    raise SystemExit(f"no {text!r} after {timeout:.0f} s:\n{self.text[-2000:]}")
                self.changed.wait(timeout=1.0)
        return time.perf_counter()

    def wait_for_end(self, timeout: float = 10.0) -> None:
        with self.changed:
            self.changed.wait_for(lambda: self.ended, timeout=timeout)


def start_play(game: str, move: str, think: float, cache_dir: str) -> dict:
    """One ``play`` start: seconds to the first prompt and from the move to the answer."""
    command = [sys.executable, "-m", "zeroplay", "play", "--game", game, "--no-color"]
    stderr_parent, stderr_child = pty.openpty()
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    started = time.perf_counter()
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=stderr_child, env=env)
    os.close(stderr_child)
    stdout, stderr = Output(process.stdout.fileno()), Output(stderr_parent)
    prompt = stdout.wait_for("your move")
    time.sleep(think)
    moved = time.perf_counter()
    process.stdin.write(f"{move}\n".encode())
    process.stdin.flush()
    answered = stdout.wait_for("engine plays")
    process.stdin.close()
    if process.wait(timeout=300) != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{stderr.text[-2000:]}")
    stderr.wait_for_end()
    os.close(stderr_parent)
    answer = next(line for line in stdout.text.splitlines() if "engine plays" in line)
    return {"seconds_to_prompt": round(prompt - started, 2),
            "seconds_from_move_to_answer": round(answered - moved, 2),
            "compiling_notice": NOTICE in stderr.text, "answer": answer.strip()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the JSON record to append to")
    parser.add_argument("--game", default="connect4", help="the game (default connect4)")
    parser.add_argument("--move", default="4", help="the move typed (default 4)")
    parser.add_argument("--think", default="0,10",
                        help="comma-separated seconds between the prompt and the move "
                             "(default 0,10)")
    parser.add_argument("--label", default="", help="a note kept in the record")
    args = parser.parse_args()
    play = (f"python -m zeroplay play --game {args.game} --no-color, move {args.move} on "
            "standard input")
    cases = []
    for think in (float(value) for value in args.think.split(",")):
        with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache_dir:
            for start in ("first", "second"):
                result = {"start": start, "think_seconds": think,
                          **start_play(args.game, args.move, think, cache_dir)}
                print(json.dumps(result), flush=True)
                cases.append(result)
    record = make_record("play-first-move", {"cases": cases},
                         {"starts": len(cases), "play": play}, label=args.label)
    write_record(args.out, record)


if __name__ == "__main__":
    main()
