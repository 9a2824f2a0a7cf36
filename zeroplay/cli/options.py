"""Implementations of the CLI subcommands, each imported only when its command runs."""

from __future__ import annotations

import argparse

from zeroplay.games import Game
from zeroplay.play.agents import Agent, make_agent


def agent_from_args(spec: str | None, game: Game, args: argparse.Namespace,
                    seed: int | None, side: int | None = None,
                    device: str | None = None) -> Agent:
    """The agent ``spec`` names, with the agent options every command shares (``--sims``,
    ``--rollout-weight``, ``--time``, ``--search``). In a match (``side`` 0 for A, 1 for
    B), ``--sims`` and ``--search`` are pairs: this side's value is used. ``device``: the
    torch device of a checkpoint's network (None: the CPU)."""
    simulations, search = args.sims, getattr(args, "search", None)
    if side is not None:
        simulations = None if simulations is None else simulations[side]
        search = None if search is None else search[side]
    return make_agent(spec, game, seed=seed, simulations=simulations,
                      rollout_weight=args.rollout_weight, time_limit=args.time,
                      search=search, device=device)
