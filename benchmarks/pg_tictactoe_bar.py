"""Tic-tac-toe's bar for the policy-gradient methods (issue 38, item 2): from scratch, within
its budget (10 minutes; REINFORCE 20), a raw policy that plays an optimal move in at least 95%
of the 4,520 positions and loses none of 1,000 games against random.

Each method trains with its recipe (``games/tictactoe.pg.toml``) in its own run folder, one
core (``OMP_NUM_THREADS=1``; A3C's actors are processes of their own), stopped by SIGTERM at
its budget. Then ``best.pt`` (chosen by the run's own evaluations) is certified on games the
run never saw: ``zeroplay eval``'s optimal-move rate and 1,000 games against a random player
seeded apart from the run's (colours alternating; the policy is deterministic, so the games
are independent draws of the random player's moves), with the exact probability of losing to
a random player beside them (every line enumerated).

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/pg_tictactoe_bar.py --methods ppo trpo \\
        --runs /tmp/bar [--seeds 0 1] [--set KEY=VALUE ...] \\
        [--record docs/results/pg_tictactoe_bar.json]

``--set`` is passed to every run (``zeroplay pg --set``); the record keeps each run's whole
configuration (its ``config.toml``).

Two invocations may run side by side, one core each (A3C's two actors want both).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pg_compare import run_for  # benchmarks/: the script's own folder is on sys.path

BUDGET_MINUTES = {"reinforce": 20.0, "a2c": 10.0, "a3c": 10.0, "ppo": 10.0, "trpo": 10.0}
OPTIMAL_BAR = 0.95
CERTIFY_GAMES = 1000
CERTIFY_SEED = 7  # the random player's seed: the runs' own evaluations use their run seed


def train(method: str, seed: int, folder: Path, minutes: float,
          settings: list[str]) -> float:
    """``zeroplay pg`` with ``method``'s recipe in ``folder`` until its recipe ends or
    ``minutes`` pass; the seconds it ran."""
    command = ["pg", "--algo", method, "--game", "tictactoe", "--run", str(folder),
               "--seed", str(seed), "--quiet"]
    for setting in settings:
        command += ["--set", setting]
    return run_for(command, minutes)


def meets_bar(optimal: float, losses: int) -> bool:
    return optimal >= OPTIMAL_BAR and losses == 0


def run_history(folder: Path) -> dict:
    """From the run's metrics: its updates, the best save's update and time, and the first
    save whose own evaluation met the bar (on the run's evaluation games, not certified)."""
    from zeroplay.evaluate.report import read_metrics

    records = read_metrics(folder)
    state = json.loads((folder / "state.json").read_text())
    saves = {r["iteration"]: r for r in records if "evaluation" in r}
    best = saves.get(state.get("best_iteration"), {})
    first = next((r for r in saves.values() if meets_bar(
        r["evaluation"].get("optimal_rate", 0.0), r["evaluation"]["vs_random"]["losses"])),
        None)
    return {"updates": records[-1]["iteration"],
            "best_update": best.get("iteration"),
            "best_seconds": round(best["elapsed"], 1) if best else None,
            "first_met_update": first["iteration"] if first else None,
            "first_met_seconds": round(first["elapsed"], 1) if first else None}


def certify(checkpoint: Path) -> dict:
    """``checkpoint``'s raw policy: optimal-move rate over the 4,520 positions, W-D-L in
    ``CERTIFY_GAMES`` games against a random player seeded ``CERTIFY_SEED``, and the exact
    probabilities over every line of a random player (``zeroplay.evaluate.exact_random``:
    a loss probability of 0 means it never loses, whatever its opponent plays)."""
    from zeroplay.evaluate.exact_random import exact_agent_match
    from zeroplay.evaluate.mistakes import evaluate_agent, load_positions
    from zeroplay.games import get_game
    from zeroplay.play.agents import RandomAgent, make_agent
    from zeroplay.play.arena import play_match

    game = get_game("tictactoe")
    raw = make_agent(str(checkpoint), game, seed=0, simulations=0)
    optimal = 1.0 - evaluate_agent(raw, load_positions(game)).overall.mistake_rate
    match = play_match(game, raw, RandomAgent(game, CERTIFY_SEED), CERTIFY_GAMES, seed=0)
    exact = exact_agent_match(game, raw)
    return {"optimal_rate": round(optimal, 4),
            "against_random": {"wins": match.wins, "draws": match.draws,
                               "losses": match.losses},
            "exact_against_random": exact,
            "met": meets_bar(optimal, match.losses)}


def measure_method(method: str, seed: int, runs: Path, settings: list[str],
                   minutes: float | None = None) -> dict:
    folder = runs / f"{method}_{seed}"
    minutes = minutes or BUDGET_MINUTES[method]
    print(f"training {method} (seed {seed}) for at most {minutes:g} minutes ...",
          file=sys.stderr, flush=True)
    seconds = train(method, seed, folder, minutes, settings)
    from zeroplay.pg.config import from_toml

    config = from_toml((folder / "config.toml").read_text(), str(folder))
    row = {"method": method, "seed": seed, "budget_minutes": minutes,
           "training_seconds": round(seconds, 1),
           "games_per_update": (config.a3c.games_per_gradient if method == "a3c"
                                else config.update.games_per_update)}
    if not (folder / "best.pt").is_file():
        row.update(error="no save within the budget", met=False)
    else:
        row.update(**run_history(folder), **certify(folder / "best.pt"))
    row["config"] = (folder / "config.toml").read_text()
    print(json.dumps(row), flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--methods", nargs="+", choices=tuple(BUDGET_MINUTES), required=True)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--runs", type=Path, required=True, help="a new folder for the runs")
    parser.add_argument("--set", dest="settings", action="append", default=[],
                        metavar="KEY=VALUE", help="a setting of every run (zeroplay pg --set)")
    parser.add_argument("--minutes", type=float, default=None,
                        help="every run's budget instead of its method's (a trial)")
    parser.add_argument("--record", default=None, help="append a record to this file")
    parser.add_argument("--label", default=None, help="the record's label (what differs)")
    args = parser.parse_args(argv)
    if args.runs.exists():
        print(f"pg_tictactoe_bar: {args.runs} exists; --runs needs a new folder",
              file=sys.stderr)
        return 2
    args.runs.mkdir(parents=True)
    rows = [measure_method(method, seed, args.runs, args.settings, args.minutes)
            for method in args.methods for seed in args.seeds]
    if args.record:
        from zeroplay.evaluate.records import make_record, write_record

        sample = {"positions": 4520, "games_against_random": CERTIFY_GAMES,
                  "random_seed": CERTIFY_SEED, "optimal_bar": OPTIMAL_BAR,
                  "seeds": args.seeds, "settings": args.settings}
        extra = {"label": args.label} if args.label else {}
        write_record(args.record, make_record("pg-tictactoe-bar", {"methods": rows}, sample,
                                              **extra))
    for row in rows:
        if "error" in row:
            print(f"{row['method']:10} seed {row['seed']}  {row['error']}")
            continue
        vs = row["against_random"]
        print(f"{row['method']:10} seed {row['seed']}  {row['updates']} updates  "
              f"optimal {row['optimal_rate']:.1%}  vs random {vs['wins']}-{vs['draws']}-"
              f"{vs['losses']}  exact loss probability "
              f"{row['exact_against_random']['losses']:.3%}  "
              f"{'met' if row['met'] else 'not met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
