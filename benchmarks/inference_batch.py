"""Network time a position against the batch size (shipped Connect Four network, the
evaluator self-play uses): how much a fuller batch can buy on this machine.

    python benchmarks/inference_batch.py [--sizes 8,16,32,64,96,128] [--repeats 30]

Run from the repository root with ``PYTHONPATH=.``. Sizes alternate within each round (so
drifting load hits them alike); the best round of each size is reported.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from zeroplay.checkpoints import shipped_checkpoint
from zeroplay.games import CONNECT4
from zeroplay.net.checkpoint import load_checkpoint
from zeroplay.net.network import NetworkEvaluator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="8,16,32,64,96,128")
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    net, _ = load_checkpoint(shipped_checkpoint("connect4"), CONNECT4)
    evaluator = NetworkEvaluator(net)
    rng = np.random.default_rng(0)
    states = []
    for _ in range(max(sizes)):  # positions from random games: realistic inputs
        state = CONNECT4.initial_state()
        for _ in range(int(rng.integers(0, 20))):
            legal = np.flatnonzero(CONNECT4.legal_mask(state))
            next_state = CONNECT4.apply(state, int(rng.choice(legal)))
            if CONNECT4.is_terminal(next_state):
                break
            state = next_state
        states.append(state)
    states = np.stack(states)
    planes = np.stack([CONNECT4.encode(s) for s in states])
    legal = np.stack([CONNECT4.legal_mask(s) for s in states])
    best = {n: float("inf") for n in sizes}
    for _ in range(args.repeats):
        for n in sizes:
            start = time.perf_counter()
            evaluator.evaluate(CONNECT4, planes[:n], legal[:n], states[:n])
            best[n] = min(best[n], (time.perf_counter() - start) / n)
    base = best[max(sizes)]
    for n in sizes:
        print(f"batch {n:4d}: {best[n] * 1e6:7.1f} us a position ({best[n] / base:.2f}x the "
              f"cost at {max(sizes)})")


if __name__ == "__main__":
    main()
