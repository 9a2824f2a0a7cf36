"""Implementations of the CLI subcommands, each imported only when its command runs."""

from __future__ import annotations

import argparse

from games import Game
from zeroplay.agents import Agent, make_agent


def agent_from_args(spec: str | None, game: Game, args: argparse.Namespace,
                    seed: int | None) -> Agent:
    """The agent ``spec`` names, with the agent options every command shares (``--sims``,
    ``--rollout-weight``, ``--time``, ``--search``)."""
    return make_agent(spec, game, seed=seed, simulations=args.sims,
                      rollout_weight=args.rollout_weight, time_limit=args.time,
                      search=getattr(args, "search", None))
