"""``zeroplay arena A B``: a match between two agents."""

from __future__ import annotations

import argparse
import json
import sys

from tqdm import tqdm

from zeroplay.cli.options import agent_from_args
from zeroplay.games import Game, get_game
from zeroplay.play.arena import (
    MatchResult,
    describe_elo,
    describe_repeats,
    opening_moves_for,
    play_match,
    plural,
)


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    agent_a = agent_from_args(args.agent_a, game, args, args.seed, side=0)
    agent_b = agent_from_args(args.agent_b, game, args, args.seed + 1, side=1)
    name_a, name_b = agent_a.name, agent_b.name
    plies = args.opening_moves
    if plies is None:
        plies = game.agent_defaults.opening_moves
    moves = 0

    def moved(count: int) -> None:  # games played together end late: show moves meanwhile
        nonlocal moves
        moves += count
        bar.set_postfix_str(f"{moves} moves played", refresh=True)

    with tqdm(total=args.games, desc=f"{name_a} vs {name_b}", unit="game",
              file=sys.stderr, disable=None) as bar:
        result = play_match(game, agent_a, agent_b, args.games, opening_plies=plies,
                            seed=args.seed, on_game_end=lambda: bar.update(1),
                            on_moves=moved)
    if args.json:
        print(json.dumps(result.as_dict()))
        return 0
    print(f"{name_a} vs {name_b}, {game.name}, {result.games} games "
          f"(colours alternating, {plies}-move random openings)")
    print(f"  {name_a}: {plural(result.wins, 'win')}, {plural(result.draws, 'draw')}, "
          f"{plural(result.losses, 'loss', 'losses')}; score {result.score:.3f}")
    print(f"  Elo difference: {describe_elo(result)}")
    print(f"  {describe_repeats(result)}")
    note = repeated_openings_note(game, result, plies)
    if note:
        print(f"  note: {note}")
    return 0


def repeated_openings_note(game: Game, result: MatchResult, plies: int) -> str | None:
    """Say so when the colour-swapped pairs outnumber the openings, and how to avoid it."""
    pairs = (result.games + 1) // 2
    if result.distinct_openings is None or result.distinct_openings >= pairs:
        return None
    longer = opening_moves_for(game, pairs, plies)
    advice = (f"; --opening-moves {longer} gives at least {pairs}" if longer is not None else "")
    return (f"{game.name} has {plural(result.distinct_openings, 'opening')} of {plies} moves "
            f"for {pairs} colour-swapped pairs, so openings repeat{advice}")
