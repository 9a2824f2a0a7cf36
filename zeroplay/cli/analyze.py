"""``zeroplay analyze``: a line-oriented JSON protocol for programs that drive the engine."""

from __future__ import annotations

import argparse
import json
import sys
from typing import TextIO

from zeroplay.cli.options import agent_from_args
from zeroplay.games import get_game
from zeroplay.play.agents import Agent
from zeroplay.play.analysis import analyze_line


def serve(game, agent: Agent, lines: TextIO, out: TextIO) -> None:
    for line in lines:
        out.write(json.dumps(analyze_line(game, agent, line)) + "\n")
        out.flush()


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    agent = agent_from_args(args.agent, game, args, args.seed)
    serve(game, agent, sys.stdin, sys.stdout)
    return 0
