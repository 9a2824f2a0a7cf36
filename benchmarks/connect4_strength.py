"""How strong a Connect Four agent is: matches, and the mistake rate on Pons' test sets.

    python benchmarks/connect4_strength.py AGENT [--games 100] [--sims N] [--seed S]
        [--rollout-weight W] [--search-option KEY=VALUE ...]
        [--pons DIR] [--range tune|certify|unseen-pons | --positions 200 --skip 0
        --sets NAME,...] [--opponents mcts:1000,random] [--record docs/results/NAME.json
        [--label TEXT]]

Matches: 100 games against each opponent (colours alternate, 2-move random openings). The 50
colour-swapped pairs cover nearly all 49 two-move openings (49 with seed 0, 48 with seeds 1
and 7), so a different ``--seed`` mainly re-draws the agents' random streams (rollouts,
tie-breaks): it replays the match with fresh randomness, e.g. to re-check an agent picked
by its score on seed 0. ``--rollout-weight`` as in the CLI (default: the game's, 0.5).
Mistake rate (the metric AlphaZero.jl reports): on positions of Pascal Pons' test sets, the
share where the agent's move is not among the moves that keep the best game-theoretic
outcome (``labels/*.tsv``; see that folder's README). Give the folder with ``--pons``, e.g.
``../shared/benchmarks/connect4-pons``; nothing is copied into the project.

Named ranges (``zeroplay.games.connect4.POSITION_RANGES``, which ``zeroplay eval --range``
shares): ``--range tune`` is the default selection (the first 200 mistake-possible
positions of each set: what recipes were chosen by), ``--range certify`` the shipped
certification set (fresh positions in the six categories, ``zeroplay/data/certify``; no
``--pons`` needed), which targets are certified on, and ``--range unseen-pons`` the Pons
positions no tuning has seen (End-Easy and Begin-Easy only). Otherwise ``--skip N`` starts after the
first N mistake-possible positions of each set, ``--positions`` counts them and ``--sets``
picks sets. ``--search-option c_puct=2.5`` (repeatable) overrides a field of the checkpoint
agent's ``SearchConfig``, e.g. ``c_puct``, ``fpu_value``; tune only on positions outside
``certify``. ``--record PATH`` appends the figures as a record (docs/results/README.md) to
PATH: ``shipped_strength.json`` or ``network_strength.json``, whose tables show it.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

import numpy as np

from zeroplay.evaluate.mistakes import (
    PositionSet,
    evaluate_agent,
    range_folder,
    read_positions,
    select_range,
)
from zeroplay.evaluate.records import experiment_of, make_record, write_record
from zeroplay.games import CONNECT4
from zeroplay.games.connect4 import PONS_SETS, POSITION_RANGES
from zeroplay.learn.config import ConfigError, typed_settings
from zeroplay.play.agents import SearchAgent, make_agent
from zeroplay.play.arena import play_match
from zeroplay.search.config import SearchConfig
from zeroplay.util.errors import UserError

SETS = PONS_SETS


def window_positions(labels: Path, limit: int, skip: int = 0) -> PositionSet:
    """``limit`` positions of a label file where a mistake is possible (some legal move
    loses the best outcome), after skipping the first ``skip`` of them."""
    return read_positions(CONNECT4, [labels]).window(skip, limit, mistake_possible_only=True)


def range_positions(labels: Path, name: str) -> PositionSet:
    """The positions of a label file in the named range (``POSITION_RANGES``); empty when
    the range leaves the file out."""
    positions = read_positions(CONNECT4, [labels])
    if labels.stem not in POSITION_RANGES[name].sets:
        return positions.take(np.zeros(0, dtype=np.int64))
    return select_range(positions, name)


def mistake_rate(agent, positions: PositionSet) -> dict:
    """The agent's mistakes among ``positions`` (all mistake-possible)."""
    count = evaluate_agent(agent, positions).overall
    return {"positions": count.positions, "mistakes": count.mistakes,
            "mistake_rate": count.mistake_rate_possible}


def search_options(pairs: list[str]) -> dict:
    """``KEY=VALUE`` strings (TOML values) as ``SearchConfig`` fields, each name and type
    checked as a run's config file is (``runconfig``)."""
    data = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep:
            raise SystemExit(f"--search-option {pair!r}: expected KEY=VALUE")
        try:
            data[key] = tomllib.loads(f"x = {value}")["x"]
        except tomllib.TOMLDecodeError:
            data[key] = value  # a bare word: a string, which the type check may refuse
    try:
        return typed_settings(SearchConfig, data, "--search-option")
    except ConfigError as error:
        raise SystemExit(str(error)) from None


def with_search_options(agent, options: dict):
    """``agent`` with its search settings changed (checkpoint and mcts agents only)."""
    if not options:
        return agent
    if not isinstance(agent, SearchAgent):
        raise SystemExit("--search-option needs a searching agent (not --sims 0)")
    agent.configure(agent.config.with_(**options))
    return agent


def strength_record(experiment: str, report: dict, games: int, label: str) -> dict:
    """The record of one run's report: each Pons set's positions and mistakes, and each
    match's W-D-L (the strength tables compute rates and intervals from them)."""
    if report["range"]:
        selection = {"range": report["range"],
                     "range_meaning": POSITION_RANGES[report["range"]].description}
    else:
        positions = {item["positions"] for item in report["mistakes"].values()}
        selection = {"range": f"{'/'.join(map(str, sorted(positions)))} mistake-possible "
                              f"positions a set after the first {report['skip']}"}
    figures = {**selection,
               "sets": {name: {"positions": item["positions"], "mistakes": item["mistakes"]}
                        for name, item in report["mistakes"].items()},
               "matches": {opponent: {key: result[key] for key in
                                      ("wins", "draws", "losses", "independent_games")}
                           for opponent, result in report["matches"].items()},
               "agent": {key: report[key] for key in
                         ("agent", "sims", "rollout_weight", "search_options")}}
    sample = {"positions": sum(item["positions"] for item in report["mistakes"].values()),
              "games_per_opponent": games, "seed": report["seed"],
              "openings": "2-move random, colours alternating", "interval": "Wilson 95%"}
    return make_record(experiment, figures, sample, label=label)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("agent")
    parser.add_argument("--games", type=int, default=100)
    parser.add_argument("--sims", type=int, default=None)
    parser.add_argument("--rollout-weight", type=float, default=None)
    parser.add_argument("--seed", type=int, default=0, help="openings and agents' seeds")
    parser.add_argument("--opponents", default="mcts:1000,random")
    parser.add_argument("--pons", type=Path, default=None, help="the connect4-pons folder")
    parser.add_argument("--range", default=None, choices=sorted(POSITION_RANGES),
                        help="a named range of positions (instead of the next three)")
    parser.add_argument("--positions", type=int, default=None, help="per test set (200)")
    parser.add_argument("--skip", type=int, default=None,
                        help="skip the first N mistake-possible positions of each set (0)")
    parser.add_argument("--sets", default=None, help="label files' names (all six)")
    parser.add_argument("--search-option", action="append", default=[], metavar="KEY=VALUE",
                        help="a SearchConfig field of the agent (repeatable)")
    parser.add_argument("--record", type=Path, default=None,
                        help="append the figures as a record to this file (e.g. "
                             "docs/results/shipped_strength.json)")
    parser.add_argument("--label", default=None,
                        help="the record's row name (default: the agent and its settings)")
    args = parser.parse_args()
    options = search_options(args.search_option)
    if args.range and (args.positions, args.skip, args.sets) != (None, None, None):
        raise SystemExit(f"--range {args.range} picks its own positions: drop --positions, "
                         "--skip and --sets")
    skip, limit = args.skip or 0, args.positions or 200
    sets = args.sets.split(",") if args.sets else (
        list(POSITION_RANGES[args.range].sets) if args.range else SETS)
    report: dict = {"agent": args.agent, "sims": args.sims, "seed": args.seed,
                    "rollout_weight": args.rollout_weight, "search_options": options,
                    "range": args.range, "skip": None if args.range else skip,
                    "matches": {}, "mistakes": {}}
    for opponent in filter(None, args.opponents.split(",")):
        agent = with_search_options(
            make_agent(args.agent, CONNECT4, seed=args.seed, simulations=args.sims,
                       rollout_weight=args.rollout_weight), options)
        result = play_match(CONNECT4, agent,
                            make_agent(opponent, CONNECT4, seed=args.seed + 1),
                            args.games, opening_plies=2, seed=args.seed)
        report["matches"][opponent] = result.as_dict()
        print(json.dumps({opponent: result.as_dict()}), flush=True)
    # A shipped range (certify) brings its own label files; the others are Pons'.
    folder = range_folder(POSITION_RANGES[args.range]) if args.range else None
    labels_dir = folder or (args.pons / "labels" if args.pons else None)
    if labels_dir is not None:
        agent = with_search_options(
            make_agent(args.agent, CONNECT4, seed=0, simulations=args.sims,
                       rollout_weight=args.rollout_weight), options)
        for name in filter(None, sets):
            labels = labels_dir / f"{name}.tsv"
            if not labels.exists():
                continue
            try:
                positions = (range_positions(labels, args.range) if args.range
                             else window_positions(labels, limit, skip))
            except UserError as error:
                raise SystemExit(str(error)) from None
            report["mistakes"][name] = mistake_rate(agent, positions)
            print(json.dumps({name: report["mistakes"][name]}), flush=True)
    print(json.dumps(report))
    if args.record:
        label = args.label or " ".join(
            [args.agent] + [f"--{key.replace('_', '-')} {report[key]}"
                            for key in ("sims", "rollout_weight") if report[key] is not None]
            + [f"--search-option {key}={value}" for key, value in options.items()])
        try:
            write_record(args.record, strength_record(experiment_of(args.record), report,
                                                      args.games, label))
        except UserError as error:
            raise SystemExit(str(error)) from None


if __name__ == "__main__":
    main()
