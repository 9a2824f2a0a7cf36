"""``zeroplay serve`` under load: N clients analysing at once, each its own game, against a
server started as a user starts it; moves answered, latency percentiles, errors.

    python benchmarks/web_load.py [--clients 20] [--requests 5] [--game connect4]
        [--agent network] [--sims 100] [--out docs/results/web_load.json]

Run from the repository root with ``PYTHONPATH=.``. Each client plays its own random game
(seeded), and for each of its positions asks ``POST /api/analyse`` at the fixed budget,
then plays the engine's best move: a move is answered when the reply is a 200 with a best
move. One warm-up analysis first (numba compiles the search in the server). Latency is from
sending the request to the full reply, so it includes the wait for a free search worker.
"""

from __future__ import annotations

import argparse
import json
import random
import socket
import statistics
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

from zeroplay.evaluate.records import make_record, write_record


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def post(url: str, body: dict, timeout: float = 600) -> tuple[int, dict]:
    request = urllib.request.Request(url, data=json.dumps(body).encode(),
                                     headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as reply:
            return reply.status, json.loads(reply.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read() or b"{}")


def client(base: str, args: argparse.Namespace, seed: int, latencies: list[float],
           errors: list[str], restarts: list[str], lock: threading.Lock) -> None:
    rng = random.Random(seed)
    moves = "".join(rng.choice("1234567") for _ in range(rng.randint(0, 6)))
    for _ in range(args.requests):
        start = time.perf_counter()
        status, record = post(f"{base}/api/analyse", {
            "game": args.game, "moves": moves, "agent": args.agent, "simulations": args.sims})
        elapsed = time.perf_counter() - start
        with lock:
            if status != 200 or not record.get("best"):
                # A random opening may have ended the game or filled a column: start afresh.
                if status == 400 or record.get("terminal"):
                    restarts.append(moves)
                    moves = ""
                    continue
                errors.append(f"{status}: {record.get('error')}")
                continue
            latencies.append(elapsed)
        moves += record["best"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--requests", type=int, default=5, help="analyses per client")
    parser.add_argument("--game", default="connect4")
    parser.add_argument("--agent", default="network")
    parser.add_argument("--sims", type=int, default=100)
    parser.add_argument("--out", default=None, help="write the figures here as JSON")
    args = parser.parse_args()

    port = free_port()
    base = f"http://127.0.0.1:{port}"
    server = subprocess.Popen([sys.executable, "-m", "zeroplay", "serve", "--port", str(port)],
                              stdout=subprocess.DEVNULL)
    try:
        for _ in range(300):
            try:
                urllib.request.urlopen(f"{base}/api/games", timeout=5).read()
                break
            except OSError:
                time.sleep(0.1)
        warm = time.perf_counter()
        post(f"{base}/api/analyse", {"game": args.game, "agent": args.agent,
                                     "simulations": args.sims})
        warm_seconds = time.perf_counter() - warm
        latencies: list[float] = []
        errors: list[str] = []
        restarts: list[str] = []  # a random opening that was illegal or over: not counted
        lock = threading.Lock()
        threads = [threading.Thread(target=client, args=(base, args, seed, latencies, errors,
                                                         restarts, lock))
                   for seed in range(args.clients)]
        start = time.perf_counter()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        wall = time.perf_counter() - start
    finally:
        server.terminate()
        server.wait(timeout=30)

    ordered = sorted(latencies)

    def percentile(q: float) -> float:
        return ordered[min(len(ordered) - 1, int(q * len(ordered)))]

    figures = {
        "moves_answered": len(latencies), "errors": len(errors), "error_samples": errors[:5],
        "games_restarted": len(restarts),
        "latency_p50_s": round(percentile(0.5), 3), "latency_p95_s": round(percentile(0.95), 3),
        "latency_mean_s": round(statistics.fmean(ordered), 3),
        "latency_max_s": round(ordered[-1], 3),
        "wall_s": round(wall, 2), "answers_per_s": round(len(latencies) / wall, 2),
        "warm_up_s": round(warm_seconds, 2),
    }
    sample = {"clients": args.clients, "requests_per_client": args.requests, "game": args.game,
              "agent": args.agent, "simulations": args.sims}
    result = make_record("web-load", figures, sample)
    print(json.dumps(result, indent=2))
    if args.out:
        write_record(Path(args.out), result)


if __name__ == "__main__":
    main()
