"""``zeroplay bench``: search speed, and OpenSpiel's C++ MCTS doing the same work."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from zeroplay.games import GAMES, Game, get_game
from zeroplay.play.agents import rollout_mcts
from zeroplay.play.perfect import is_exhaustive
from zeroplay.search.config import SearchConfig
from zeroplay.search.evaluators import UniformEvaluator
from zeroplay.search.searcher import Searcher


def _best_of(repeats: int, work) -> float:
    """Fastest wall time of ``repeats`` runs of ``work()`` (the machines are shared)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def tree_only(game: Game, trees: int, simulations: int, repeats: int) -> float:
    """Simulations a second with the uniform evaluator: B trees searched in lockstep."""
    searcher = Searcher(game, UniformEvaluator(), SearchConfig(simulations=simulations,
                                                               reuse_tree=False), trees)
    slots = np.arange(trees)

    def work() -> None:
        for slot in slots:
            searcher.set_root(int(slot), game.initial_state())
        searcher.search(slots)

    work()  # compile or load the cache
    return trees * simulations / _best_of(repeats, work)


def bench_openings(game: Game, count: int, seed: int = 7) -> list[list[int]]:
    """The empty board and ``count - 1`` openings of 4 random moves, as action lists."""
    rng = np.random.default_rng(seed)
    openings: list[list[int]] = [[]]
    while len(openings) < count:
        state, actions = game.initial_state(), []
        for _ in range(4):
            actions.append(int(rng.choice(game.legal_actions(state))))
            state = game.apply(state, actions[-1])
        openings.append(actions)
    return openings


def rollout_mcts_speed(game: Game, openings, simulations: int, repeats: int) -> float:
    """Simulations a second of rollout MCTS, one search of a fresh tree per position."""
    agent = rollout_mcts(game, simulations)
    positions = []
    for actions in openings:
        state = game.initial_state()
        for action in actions:
            state = game.apply(state, action)
        positions.append(state)

    def work() -> None:
        for state in positions:
            agent.reset(1)
            agent.analyze(state)

    work()
    return len(positions) * simulations / _best_of(repeats, work)


def openspiel_speed(game: Game, openings, simulations: int, repeats: int) -> float | None:
    """The same work with ``pyspiel.MCTSBot`` (C++): one random rollout a leaf, solver on.

    The game names its OpenSpiel twin (``Game.openspiel_name``; None: skipped), whose
    actions it numbers as we do (Connect Four's columns 0-6, tic-tac-toe's cells row-major).
    """
    if game.openspiel_name is None:
        return None
    try:
        import pyspiel
    except ImportError:
        return None
    spiel_game = pyspiel.load_game(game.openspiel_name)

    def work() -> None:
        for actions in openings:
            state = spiel_game.new_initial_state()
            for action in actions:
                state.apply_action(action)
            bot = pyspiel.MCTSBot(spiel_game, pyspiel.RandomRolloutEvaluator(1, 0), 2.0,
                                  simulations, 1000, True, 0, False)
            bot.step(state)

    work()
    return len(openings) * simulations / _best_of(repeats, work)


# The game self-play is measured on (the report's keys and RESULTS.md's rows name it).
SELFPLAY_GAME = "connect4"
SELFPLAY_KINDS = ("", "_float32", "_no_cache", "_continuous", "_gumbel")
SELFPLAY_ROWS = tuple(f"selfplay_{SELFPLAY_GAME}{kind}" for kind in SELFPLAY_KINDS)
DEFAULT, FLOAT32, NO_CACHE, CONTINUOUS, GUMBEL = SELFPLAY_ROWS


def selfplay_throughput(quick: bool, precision: str = "auto", cache: bool = True,
                        slots: int = 0, search: str = "puct") -> dict:
    """Self-play with the default configuration of ``SELFPLAY_GAME`` and its shipped network (an
    untrained one of the same shape where none is installed): positions a second, where the
    wall time goes, and what the evaluation cache saves (``cache`` False turns it off).
    ``slots`` > 0 plays twice the games on that many continuous slots instead of lock-step;
    ``search`` picks PUCT or Gumbel root search."""
    import torch

    from zeroplay.checkpoints import shipped_checkpoint
    from zeroplay.learn.config import default_config
    from zeroplay.learn.selfplay import play_games
    from zeroplay.net.checkpoint import load_checkpoint
    from zeroplay.net.network import NetworkEvaluator, PolicyValueNet

    game = get_game(SELFPLAY_GAME)
    config = default_config(game.name)
    selfplay = config.selfplay
    if quick:
        selfplay = replace(selfplay, games_per_iteration=8, simulations=16)
    if not cache:
        selfplay = replace(selfplay, cache_entries=0)
    selfplay = replace(selfplay, search=search)
    if slots:
        selfplay = replace(selfplay, parallel_games=slots,
                           games_per_iteration=2 * selfplay.games_per_iteration)
    shipped = shipped_checkpoint(game.name)
    if shipped is not None:
        net, _ = load_checkpoint(shipped, game)
    else:
        torch.manual_seed(0)
        net = PolicyValueNet(game, config.network)
    evaluator = NetworkEvaluator(net, torch.device("cpu"), precision)
    warm_up = replace(selfplay, games_per_iteration=2)
    play_games(game, evaluator, warm_up, seed=0)
    _, stats = play_games(game, evaluator, selfplay, seed=1)
    other = stats.seconds - stats.inference_seconds - stats.search_seconds
    return {
        "games": stats.games,
        "slots": selfplay.parallel_games or selfplay.games_per_iteration,
        "mean_batch": stats.mean_batch,
        "simulations": selfplay.simulations,
        "search": selfplay.search,
        "network": f"shipped {game.name}.pt" if shipped else "untrained, default shape",
        "cache_entries": selfplay.cache_entries,
        "positions_per_second": stats.positions_per_second,
        "games_per_second": stats.games_per_second,
        "inference_share": stats.inference_seconds / stats.seconds,
        "search_share": stats.search_seconds / stats.seconds,
        "other_share": other / stats.seconds,
        "failed_expansions": stats.failed_expansions,
        "cache_hit_rate": stats.cache_hits / stats.cache_lookups if cache else None,
        "network_evaluations_per_position":
            (stats.cache_lookups - stats.cache_hits) / stats.positions if cache else None,
        "torch_threads": torch.get_num_threads(),
        "precision": str(evaluator.dtype).removeprefix("torch."),
    }


def bench_record(report: dict, label: str | None = None) -> dict:
    """The report as a record (docs/results/README.md): its self-play part as the rows of
    docs/RESULTS.md's bench table, and the whole report beside them."""
    from zeroplay.evaluate.records import make_record

    rows = []
    for key in SELFPLAY_ROWS:
        sp = report[key]
        slots = ("lock-step" if sp["slots"] == sp["games"]
                 else f"{sp['games']} games on {sp['slots']} continuous slots")
        cache = "no cache" if sp["cache_hit_rate"] is None else "cache"
        evaluations = sp["network_evaluations_per_position"]
        rows.append({"self_play": f"{'PUCT' if sp['search'] == 'puct' else 'Gumbel'}, {slots}, "
                                  f"{cache}, {sp['precision']}",
                     "mean_batch": sp["mean_batch"], "cache_hit_rate": sp["cache_hit_rate"],
                     "evaluations_per_position": (f"({sp['simulations']} simulations)"
                                                  if evaluations is None
                                                  else round(evaluations)),
                     "positions_per_second": sp["positions_per_second"],
                     "failed_expansions": sp["failed_expansions"]})
    first = report[SELFPLAY_ROWS[0]]
    sample = {"simulations": first["simulations"], "games": first["games"], "runs": 1}
    return make_record("bench", {"selfplay": rows, "report": report}, sample,
                       label=label or first["network"])


def run(args: argparse.Namespace) -> int:
    quick = args.quick
    repeats = 1 if quick else 3
    report: dict = {"tree_only": {}, "rollout_mcts": {}, "openspiel_mcts": {}, "ratio": {}}
    for game in GAMES.values():
        report["tree_only"][game.name] = tree_only(game, 16 if quick else 64,
                                                   200 if quick else 800, repeats)
    simulations = 200 if quick else 2000
    for game in GAMES.values():
        openings = bench_openings(game, 2 if quick else 5)
        ours = rollout_mcts_speed(game, openings, simulations, repeats)
        report["rollout_mcts"][game.name] = ours
        theirs = openspiel_speed(game, openings, simulations, repeats)
        report["openspiel_mcts"][game.name] = theirs
        report["ratio"][game.name] = None if theirs is None else ours / theirs
    report["rollout_simulations_per_search"] = simulations
    report[DEFAULT] = selfplay_throughput(quick)
    # float32 in the same run, as the baseline that the automatic choice is measured against
    report[FLOAT32] = selfplay_throughput(quick, "float32")
    report["selfplay_speedup_over_float32"] = (
        report[DEFAULT]["positions_per_second"] / report[FLOAT32]["positions_per_second"])
    # and without the evaluation cache, as the baseline of what it saves
    report[NO_CACHE] = selfplay_throughput(quick, cache=False)
    report["selfplay_cache_speedup"] = (
        report[DEFAULT]["positions_per_second"] / report[NO_CACHE]["positions_per_second"])
    # the same slots kept full: twice the games, a slot starting the next as one ends
    slots = report[DEFAULT]["slots"]
    report[CONTINUOUS] = selfplay_throughput(quick, slots=slots)
    report[GUMBEL] = selfplay_throughput(quick, search="gumbel")
    report["selfplay_continuous_speedup"] = (
        report[CONTINUOUS]["positions_per_second"] / report[DEFAULT]["positions_per_second"])
    if getattr(args, "record", None):
        from pathlib import Path

        from zeroplay.evaluate.records import write_record
        write_record(Path(args.record), bench_record(report, getattr(args, "label", None)))
    if args.json:
        print(json.dumps(report))
        return 0
    print(f"simulations per second (one core; best of {repeats})")
    for game in GAMES.values():
        name = game.name
        print(f"  {name:>9}  tree only (uniform, batched): {report['tree_only'][name]:>12,.0f}")
        print(f"  {name:>9}  rollout MCTS:                 {report['rollout_mcts'][name]:>12,.0f}")
        theirs = report["openspiel_mcts"][name]
        if theirs is None:
            print(f"  {name:>9}  OpenSpiel MCTSBot: skipped (pip install 'zeroplay[bench]')")
        else:
            print(f"  {name:>9}  OpenSpiel C++ MCTSBot:        {theirs:>12,.0f}   "
                  f"zeroplay is {report['ratio'][name]:.1f}x")
            if is_exhaustive(game):
                print("             (not like for like: OpenSpiel's solver proves the small game "
                      "and stops its search early; zeroplay runs every simulation)")
    sp = report[DEFAULT]
    print(f"self-play, {SELFPLAY_GAME}, {sp['network']}, {sp['simulations']} sims:")
    for key in SELFPLAY_ROWS:
        sp = report[key]
        how = ("lock-step" if sp["slots"] == sp["games"] else "continuous")
        print(f"  {sp['search']}, {sp['games']} games on {sp['slots']} slots ({how}), mean "
              f"network batch {sp['mean_batch']:.1f}:")
        cache = "no cache" if sp["cache_hit_rate"] is None else (
            f"cache hits {sp['cache_hit_rate']:.1%}, "
            f"{sp['network_evaluations_per_position']:.0f} network evaluations a position")
        print(f"    {sp['precision']:>8}, {cache}: {sp['positions_per_second']:.1f} positions/s;"
              f" inference {sp['inference_share']:.0%}, search {sp['search_share']:.0%}, "
              f"other {sp['other_share']:.0%}; failed expansions {sp['failed_expansions']}")
    print(f"  automatic precision ({report[DEFAULT]['precision']}): "
          f"{report['selfplay_speedup_over_float32']:.2f}x float32; the cache: "
          f"{report['selfplay_cache_speedup']:.2f}x; continuous slots: "
          f"{report['selfplay_continuous_speedup']:.2f}x")
    return 0
