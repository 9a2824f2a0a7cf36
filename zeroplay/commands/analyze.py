"""``zeroplay analyze``: a line-oriented JSON protocol for programs that drive the engine."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TextIO

from zeroplay.agents import Agent
from zeroplay.commands import agent_from_args
from zeroplay.games import IllegalMoveError, get_game


def analyze_line(game, agent: Agent, line: str) -> dict:
    """The JSON object for one input line."""
    moves = line.strip()
    try:
        state, _ = game.play_sequence(moves)
    except IllegalMoveError as error:
        return {"moves": moves, "error": str(error)}
    terminal = game.is_terminal(state)
    record = {
        "moves": moves,
        "to_move": game.to_move(state),
        "legal": [] if terminal else [game.format_move(a) for a in game.legal_actions(state)],
        "terminal": terminal,
        "winner": game.winner(state),
        "best": None,
    }
    if terminal:
        return record
    analysis = agent.analyze(state)
    record["best"] = game.format_move(analysis.best)
    if analysis.visits is not None:
        record["visits"] = {
            game.format_move(a): int(n) for a, n in enumerate(analysis.visits) if n > 0
        }
    if analysis.policy is not None:
        record["policy"] = _per_move(game, analysis.policy)
    if analysis.value is not None:
        record["value"] = round(float(analysis.value), 4)
    if analysis.exact is not None:  # the perfect agent: did its solver finish in time?
        record["exact"] = analysis.exact
    if analysis.scores is not None:
        record["scores"] = {game.format_move(a): int(analysis.scores[a])
                            for a in game.legal_actions(state)}
    if analysis.network_policy is not None:
        record["network_policy"] = _per_move(game, analysis.network_policy)
        record["network_value"] = round(float(analysis.network_value), 4)
    return record


def _per_move(game, probabilities) -> dict[str, float]:
    return {game.format_move(a): round(float(p), 4) for a, p in enumerate(probabilities) if p > 0}


def serve(game, agent: Agent, lines: TextIO, out: TextIO) -> None:
    for line in lines:
        out.write(json.dumps(analyze_line(game, agent, line)) + "\n")
        out.flush()


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    agent = agent_from_args(args.agent, game, args, args.seed)
    serve(game, agent, sys.stdin, sys.stdout)
    return 0
