"""The Python interface: what a notebook needs, in a few stable functions.

    import zeroplay
    game = zeroplay.load_game("connect4")
    engine = zeroplay.load_agent(None, game)            # the shipped network
    zeroplay.analyse(engine, "4453")                    # the same record `analyze` prints
    zeroplay.play_match(engine, zeroplay.load_agent("mcts:200", game), games=10)
    run = zeroplay.open_run("runs/connect4")            # configuration, metrics, best.pt

These names are re-exported by ``zeroplay`` and kept stable; the modules behind them may
change.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from zeroplay.games import Game, get_game
from zeroplay.learn.config import RunConfig, from_toml
from zeroplay.play.agents import Agent, make_agent
from zeroplay.play.arena import MatchResult
from zeroplay.play.arena import play_match as _play_match


def load_game(name: str) -> Game:
    """A game by name (``"tictactoe"``, ``"connect4"``)."""
    return get_game(name)


def load_agent(spec: str | None, game: str | Game, *, seed: int | None = None,
               simulations: int | None = None,
               rollout_weight: float | None = None) -> Agent:
    """An agent by its command-line spelling (``random``, ``mcts:N``, ``perfect``, a
    checkpoint path; None: the shipped network for the game)."""
    game = get_game(game) if isinstance(game, str) else game
    return make_agent(spec, game, seed=seed, simulations=simulations,
                      rollout_weight=rollout_weight)


def analyse(agent: Agent, moves: str = "") -> dict:
    """The agent's analysis of the position after ``moves`` (e.g. ``"4453"``): the record
    ``zeroplay analyze`` prints for that line (``error`` set for a bad sequence)."""
    from zeroplay.play.analysis import analyze_line

    return analyze_line(agent.game, agent, moves)


analyze = analyse  # the command's spelling works in Python too


def play_match(agent_a: Agent, agent_b: Agent, games: int = 100, *,
               opening_moves: int | None = None, seed: int = 0) -> MatchResult:
    """A match of ``games`` games, colours alternating (``zeroplay arena``)."""
    game = agent_a.game
    plies = game.agent_defaults.opening_moves if opening_moves is None else opening_moves
    return _play_match(game, agent_a, agent_b, games, opening_plies=plies, seed=seed)


@dataclass(frozen=True)
class RunRecord:
    """A run folder as read from disk (``zeroplay selfplay --run``): nothing is changed."""

    folder: Path
    config: RunConfig
    iteration: int  # the last finished iteration
    metrics: list[dict]  # one record per finished iteration
    best: Path | None  # the best network so far (a checkpoint agent's spec)


def open_run(folder: str | Path) -> RunRecord:
    """Read a run folder: its configuration, metrics and best network."""
    folder = Path(folder)
    config_text = (folder / "config.toml").read_text()
    game = next(line.split("=", 1)[1].strip().strip('"') for line in config_text.splitlines()
                if line.startswith("game"))
    config = from_toml(config_text, game)
    state_path = folder / "state.json"
    iteration = json.loads(state_path.read_text())["iteration"] if state_path.exists() else 0
    metrics_path = folder / "metrics.jsonl"
    metrics = [json.loads(line) for line in metrics_path.read_text().splitlines() if line] \
        if metrics_path.exists() else []
    best = folder / "best.pt"
    return RunRecord(folder, config, iteration,
                     [m for m in metrics if m["iteration"] <= iteration],
                     best if best.exists() else None)
