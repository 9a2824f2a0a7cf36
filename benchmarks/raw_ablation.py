"""Raw networks side by side on the same Connect Four positions: each network's mistakes with
Wilson intervals and, against the first network named, McNemar's exact test over the
positions where only one of the two erred (paired, so far more sensitive than comparing
two rates).

    PYTHONPATH=. python benchmarks/raw_ablation.py --pons ../shared/benchmarks/connect4-pons/labels
        NAME=CHECKPOINT [NAME=CHECKPOINT ...] [--label TEXT] [--record FILE]

The position sets, every one with the raw network's move (``--sims 0``):

* ``tune``: Pons' first 200 positions of each of his six sets, every position counted
  (AlphaZero.jl's denominator; the recipe-ablation table's measure);
* ``pons``: all 5,690 of his positions, every one counted (``tune`` among them): the set
  that decides an ablation;
* ``certify``: the shipped certification set (1,200 mistake-possible positions none of
  his, seen by no tuning): what the decision is checked on.

``--sims N`` compares the networks' agents instead (N simulations a move, the rest at the
checkpoint agent's defaults; ``--sims 800`` is the default agent), on the two sets its
mistake rates are quoted on, mistake-possible positions only:

* ``tune``: Pons' first 200 mistake-possible positions of each set (``--range tune``);
* ``certify``: as above, with each of its six categories counted too.

``--record FILE`` appends a record (docs/results/README.md): experiment ``raw-ablation``,
shown in docs/RESULTS.md ("Weight averaging", "A time budget"), or ``agent-ablation`` with
``--sims`` (its table in docs/RESULTS.md, "The recipe of 2026-12-24 over 180 iterations").
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from zeroplay.evaluate.mistakes import (
    Evaluation,
    PositionSet,
    evaluate_agent,
    network_moves,
    range_positions,
    read_positions,
)
from zeroplay.evaluate.records import make_record, write_record
from zeroplay.games import get_game
from zeroplay.net.checkpoint import load_checkpoint
from zeroplay.net.network import NetworkEvaluator, PolicyValueNet
from zeroplay.play.agents import Agent, make_agent
from zeroplay.util.errors import UserError
from zeroplay.util.stats import mcnemar_exact, wilson_interval


def position_sets(pons: Path) -> dict[str, PositionSet]:
    game = get_game("connect4")
    every = read_positions(game, [pons])
    return {"tune": every.head(200), "pons": every, "certify": range_positions(game, "certify")}


def agent_position_sets(pons: Path) -> dict[str, PositionSet]:
    game = get_game("connect4")
    return {"tune": range_positions(game, "tune", [pons]),
            "certify": range_positions(game, "certify")}


def mistakes_of(net: PolicyValueNet, positions: PositionSet) -> np.ndarray:
    """Per position, whether the raw network's move loses the position's best outcome."""
    evaluator = NetworkEvaluator(net, precision="float32")
    chosen = network_moves(evaluator, positions.game, positions)
    return Evaluation("network", positions, chosen, 0.0).mistakes


def agent_mistakes_of(agent: Agent, positions: PositionSet) -> np.ndarray:
    """Per position, whether the agent's move (a fresh search) loses its best outcome."""
    return evaluate_agent(agent, positions).mistakes


def compare(networks: dict[str, str], sets: dict[str, PositionSet], sims: int = 0) -> dict:
    """Each set's size, each network's mistakes on it (and, on ``tune``, by Pons set; with
    ``sims`` above 0, the agents' and on ``certify`` by category too), and the pairs
    against the first network."""
    figures: dict = {"sets": {}, "tune_by_pons_set": {}}
    if sims:
        figures["certify_by_set"] = {}
    reference = next(iter(networks))
    game = get_game("connect4")
    if sims:
        players = {label: make_agent(path, game, seed=0, simulations=sims)
                   for label, path in networks.items()}
        errors_of = agent_mistakes_of
    else:
        players = {label: load_checkpoint(path, game)[0] for label, path in networks.items()}
        errors_of = mistakes_of
    for name, positions in sets.items():
        errs = {label: errors_of(player, positions) for label, player in players.items()}
        entry = {"positions": len(positions),
                 "mistakes": {label: int(e.sum()) for label, e in errs.items()},
                 "pairs": {}}
        for label, e in errs.items():
            if label == reference:
                continue
            only_reference = int((errs[reference] & ~e).sum())
            only_this = int((e & ~errs[reference]).sum())
            entry["pairs"][label] = {"only_reference": only_reference, "only_this": only_this,
                                     "p": mcnemar_exact(only_reference, only_this)}
        figures["sets"][name] = entry
        by_set = {"tune": "tune_by_pons_set", "certify": "certify_by_set"}.get(name)
        if by_set in figures:
            for label, e in errs.items():
                figures[by_set][label] = {
                    set_name: int(e[positions.set_index == index].sum())
                    for index, set_name in enumerate(positions.set_names)}
            figures[f"{by_set}_positions"] = {
                set_name: int((positions.set_index == index).sum())
                for index, set_name in enumerate(positions.set_names)}
    figures["reference"] = reference
    return figures


def report(figures: dict) -> str:
    lines = []
    for name, entry in figures["sets"].items():
        lines.append(f"{name}: {entry['positions']:,} positions")
        for label, mistakes in entry["mistakes"].items():
            low, high = wilson_interval(mistakes, entry["positions"])
            line = (f"  {label:24s} {mistakes:5d} ({mistakes / entry['positions']:.2%}, "
                    f"{low:.2%}-{high:.2%})")
            pair = entry["pairs"].get(label)
            if pair:
                line += (f"  vs {figures['reference']}: {pair['only_reference']} fixed, "
                         f"{pair['only_this']} new, McNemar p = {pair['p']:.3g}")
            lines.append(line)
    return "\n".join(lines)


def parse_networks(specs: list[str]) -> dict[str, str]:
    networks = {}
    for spec in specs:
        label, sep, path = spec.partition("=")
        if not sep or not label or not path:
            raise UserError(f"{spec!r}: give each network as NAME=CHECKPOINT")
        if label in networks:
            raise UserError(f"{label!r} is named twice")
        networks[label] = path
    if len(networks) < 2:
        raise UserError("name at least two networks: the first is the reference")
    return networks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("networks", nargs="+", metavar="NAME=CHECKPOINT")
    parser.add_argument("--pons", required=True, type=Path,
                        help="the folder of Pons' label files (his six sets)")
    parser.add_argument("--sims", type=int, default=0, metavar="N",
                        help="compare the agents with N simulations a move (800: the "
                             "default agent) instead of the raw networks (0, the default)")
    parser.add_argument("--label", default="", help="what the record compares")
    parser.add_argument("--record", default=None, help="append a record to this file")
    args = parser.parse_args()
    try:
        if args.sims < 0:
            raise UserError(f"--sims {args.sims}: expected 0 (the raw network) or more")
        networks = parse_networks(args.networks)
        sets = agent_position_sets(args.pons) if args.sims else position_sets(args.pons)
        figures = compare(networks, sets, args.sims)
    except UserError as error:
        raise SystemExit(str(error)) from None
    print(report(figures))
    if args.record:
        if args.sims:
            experiment = "agent-ablation"
            sample = {"agent": f"each network's agent, {args.sims} simulations a move, "
                               "the rest at the checkpoint agent's defaults, seed 0",
                      "sims": args.sims,
                      "sets": {"tune": "Pons' first 200 mistake-possible of each set",
                               "certify": "the shipped certification set, mistake-possible"},
                      "networks": networks}
        else:
            experiment = "raw-ablation"
            sample = {"raw": "the most probable legal move of each network's policy",
                      "sets": {"tune": "Pons' first 200 of each set, all counted",
                               "pons": "all of Pons' positions, all counted",
                               "certify": "the shipped certification set, mistake-possible"},
                      "networks": networks}
        write_record(Path(args.record), make_record(experiment, figures, sample,
                                                    label=args.label))


if __name__ == "__main__":
    main()
