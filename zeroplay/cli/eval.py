"""``zeroplay eval AGENT --game G``: the agent's mistake rate against perfect play."""

from __future__ import annotations

import argparse
import json
import sys
import textwrap

from tqdm import tqdm

from zeroplay.cli.options import agent_from_args
from zeroplay.evaluate.mistakes import (
    STAGES,
    Evaluation,
    MistakeCount,
    PositionRangeError,
    PositionSet,
    evaluate_agent,
    load_positions,
    range_positions,
    stage_description,
)
from zeroplay.evaluate.playout import (
    DRAWN,
    WON,
    PlayOut,
    perfect_defender,
    play_out,
    select_play_out,
)
from zeroplay.games import Game, get_game
from zeroplay.util.errors import UserError

PER_OUTCOME = 200  # --per-outcome's default


def positions_for(game: Game, args: argparse.Namespace) -> PositionSet:
    """The position set ``--positions`` with ``--skip`` and ``--limit``, or ``--range``,
    select."""
    skip, limit, named = args.skip, args.limit, args.range
    if named is not None and (skip or limit):
        raise PositionRangeError(f"--range {named} picks its own positions: drop --skip and "
                                 "--limit")
    if named is not None:
        return range_positions(game, named, args.positions)
    positions = load_positions(game, args.positions)
    return positions.window(skip, limit) if skip or limit else positions


def evaluate(spec: str, game: Game, positions: PositionSet, args: argparse.Namespace,
             label: str = "") -> Evaluation:
    """Build the agent ``spec`` names and evaluate it, with a progress bar on stderr."""
    agent = agent_from_args(spec, game, args, args.seed)
    with tqdm(total=len(positions), desc=label or agent.name, unit="pos", file=sys.stderr,
              disable=None, leave=False) as bar:
        return evaluate_agent(agent, positions, progress=bar.update)


def _percent(rate: float | None, interval: tuple[float, float] | None) -> str:
    if rate is None or interval is None:
        return "-"
    return f"{100 * rate:.1f}% ({100 * interval[0]:.1f}-{100 * interval[1]:.1f})"


def format_table(evaluation: Evaluation) -> str:
    """The stage table (and one row per label file when there are several)."""
    positions = evaluation.positions
    game = positions.game
    rows: list[tuple[str, MistakeCount]] = [(s, evaluation.stages[s]) for s in STAGES]
    rows.append(("overall", evaluation.overall))
    if len(positions.set_names) > 1:
        rows += [(name, count) for name, count in evaluation.sets.items()]
    fallback = evaluation.fallback_count
    if fallback is not None:
        rows.append(("fallback", fallback))
    width = max(8, *(len(name) for name, _ in rows))
    header = (f"{'':{width}}  {'positions':>9}  {'mistake-possible':>16}  {'mistakes':>8}  "
              f"{'rate of all positions':>22}  {'rate of mistake-possible':>24}")
    lines = [f"{evaluation.agent} on {game.name}: {len(positions)} positions "
             f"({positions.description}), {evaluation.seconds:.1f} s", header]
    for index, (name, count) in enumerate(rows):
        if index == len(STAGES) + 1 and len(positions.set_names) > 1:
            lines.append("by set")
        lines.append(
            f"{name:{width}}  {count.positions:>9}  {count.mistake_possible:>16}  "
            f"{count.mistakes:>8}  {_percent(count.mistake_rate, count.interval):>22}  "
            f"{_percent(count.mistake_rate_possible, count.interval_possible):>24}")
    lines += textwrap.wrap(
        "A mistake: a move that loses the best game-theoretic outcome (win > draw > loss). "
        "Rates: mistakes / all positions, and mistakes / mistake-possible positions (where "
        "some legal move loses the outcome); Wilson 95% intervals in brackets. "
        f"Stages: {stage_description(game)}." + (
            " fallback: the positions where the solver ran out of time (--time) and the "
            "fallback agent moved; they are left out of the rows above, which count the "
            "solver's moves only." if fallback is not None else ""), 100)
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    if not args.play_out and (args.stones is not None or args.per_outcome is not None):
        raise UserError("--stones and --per-outcome select positions for --play-out: add it")
    positions = positions_for(game, args)
    if args.play_out:
        return run_play_out(game, positions, args)
    evaluation = evaluate(args.agent, game, positions, args)
    if args.json:
        print(json.dumps(evaluation.as_dict()))
    else:
        print(format_table(evaluation))
    return 0


def run_play_out(game: Game, positions: PositionSet, args: argparse.Namespace) -> int:
    """``--play-out``: the agent plays on from each won and drawn position against the
    perfect agent; a table, or ``--json`` with every game."""

    per_outcome = PER_OUTCOME if args.per_outcome is None else args.per_outcome
    chosen = select_play_out(positions, args.stones, per_outcome)
    if not len(chosen):
        raise UserError("--play-out: no won or drawn position among those selected"
                        + (f" with {args.stones[0]}-{args.stones[1]} stones"
                           if args.stones else ""))
    defender = perfect_defender(game, args.seed + 1, args.time)
    agent = agent_from_args(args.agent, game, args, args.seed)
    moves = 0

    def moved(count: int) -> None:  # games played together end late: show moves meanwhile
        nonlocal moves
        moves += count
        bar.set_postfix_str(f"{moves} moves played", refresh=False)

    with tqdm(total=len(chosen), desc=f"{agent.name} vs perfect", unit="game",
              file=sys.stderr, disable=None, leave=False) as bar:
        result = play_out(agent, chosen, defender, seed=args.seed,
                          on_game_end=lambda: bar.update(1), on_moves=moved)
    if args.json:
        print(json.dumps({**result.as_dict(), "stones": args.stones,
                          "per_outcome": per_outcome}))
    else:
        print(format_play_out(result, args.stones))
    return 0


def format_play_out(result: PlayOut, stones: tuple[int, int] | None) -> str:
    """The won table (converted) and the drawn table (held, losses), by stage."""
    positions = result.positions
    game = positions.game
    window = f"{stones[0]}-{stones[1]} stones" if stones else "any number of stones"
    lines = [f"{result.agent} on {game.name} playing on against {result.defender}: "
             f"{len(positions)} positions ({positions.description}; {window}), "
             f"{result.seconds:.1f} s"]
    for outcome, title, verb in ((WON, "won positions", "converted"),
                                 (DRAWN, "drawn positions", "held")):
        rows = [*result.stages(outcome).items(), ("overall", result.outcome(outcome))]
        if len(positions.set_names) > 1:
            rows += [("by set", None), *result.sets(outcome).items()]
        width = max(14, *(len(name) for name, _ in rows))
        lines.append(f"{title:{width + 2}}  {'positions':>9}  {verb:>9}  {'wins':>5}  "
                     f"{'draws':>5}  {'losses':>6}  {verb + ' rate':>22}")
        for name, count in rows:
            lines.append(f"  {name}" if count is None else
                         f"  {name:{width}}  {count.positions:>9}  {count.kept:>9}  "
                         f"{count.wins:>5}  {count.draws:>5}  {count.losses:>6}  "
                         f"{_percent(count.rate, count.interval):>22}")
    fallback = int(result.fallback_moves.sum())
    lines.append(f"fallback: {fallback} of the defender's moves, in {result.games_with_fallback}"
                 f" of {len(positions)} games, were its fallback's (the solver ran out of "
                 "time), so that defence was not perfect" if fallback else
                 "fallback: none (the solver proved every defending move)")
    lines += textwrap.wrap(
        "Converted: won from a won position; held: drawn or won from a drawn one. Wilson 95% "
        f"intervals in brackets. Stages, by the starting position: {stage_description(game)}.",
        100)
    return "\n".join(lines)
