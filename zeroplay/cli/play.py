"""``zeroplay play --human``: a game against the engine in the terminal (the session
itself: ``zeroplay.cli.play_session``)."""

from __future__ import annotations

import argparse
import contextlib
import copy
import os
import sys
import threading

from zeroplay.cli.options import agent_from_args
from zeroplay.cli.play_session import EVALUATION_NOTE, HumanGame, searching_agent, short
from zeroplay.games import Game, IllegalMoveError, get_game
from zeroplay.play.agents import Agent
from zeroplay.util.errors import UserError


def _use_color(args: argparse.Namespace) -> bool:
    if args.no_color or os.environ.get("NO_COLOR") or os.environ.get("TERM") == "dumb":
        return False
    return sys.stdout.isatty()


def start_warm_up(agent: Agent) -> threading.Thread | None:
    """Compile (or load from numba's cache) the engine's search in a background thread, so
    that it is ready, or nearly, when the player has chosen a first move; None when the
    engine does not search."""
    engine = searching_agent(agent)
    if engine is None:
        return None
    from zeroplay.search.searcher import warm_up

    # The rules that drawing the board calls are compiled here first: the warm-up holds
    # numba's compile lock for seconds at a time, and the board must not wait for it.
    game, state = agent.game, agent.game.initial_state()
    game.apply(state, game.legal_actions(state)[0])
    game.encode(state)
    # A copy: the warm-up search must not move the engine's random numbers on (--seed).
    evaluator = copy.deepcopy(engine.evaluator)

    def run_quietly() -> None:
        # An error here is the engine's own search's too: it reports it when it meets it.
        with contextlib.suppress(Exception):
            warm_up(game, evaluator, engine.config)

    thread = threading.Thread(target=run_quietly, name="warm-up", daemon=True)
    thread.start()
    return thread


def _start_actions(game: Game, moves: str | None) -> list[int]:
    """The moves of ``--position`` (none: the empty board); a one-line error when they are
    not a game in progress."""
    if not moves:
        return []
    try:
        state, actions = game.play_sequence(moves)
    except IllegalMoveError as error:
        raise UserError(f"--position {short(moves)}: {error}") from None
    if game.is_terminal(state):
        raise UserError(f"--position {short(moves)}: the game is already over")
    return actions


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    device = None
    if args.device:
        from zeroplay.net.network import pick_device

        device = str(pick_device(args.device))
    agent = agent_from_args(args.agent, game, args, args.seed, device=device)
    start = _start_actions(game, args.position)
    warming = start_warm_up(agent)
    code = play_games(args, game, agent, start, warming)
    finish_warm_up(warming, code)
    return code


def finish_warm_up(warming: threading.Thread | None, code: int) -> None:
    """Wait for the background compile before the process ends: numba cannot stop one, and
    a process that exits while one runs in a thread aborts ("terminate called without an
    active exception"). Its result is cached, so the next start is quick. A second Ctrl-C
    leaves at once."""
    if warming is None or not warming.is_alive():
        return
    if sys.stderr.isatty():
        print("one moment: the engine's search is being cached for the next start",
              file=sys.stderr, flush=True)
    try:
        warming.join()
    except KeyboardInterrupt:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code or 130)


def play_games(args: argparse.Namespace, game: Game, agent: Agent, start: list[int],
               warming: threading.Thread | None) -> int:
    """Games at the terminal until the player stops; the exit status."""
    human = 1 if args.human_first else 2
    interactive = sys.stdin.isatty()
    color = _use_color(args)
    offer = (f"Another game from the position {game.format_sequence(start)}, colours "
             "swapped? [y/N] " if start else "Another game, colours swapped? [y/N] ")
    try:
        while True:
            print(f"{game.name}: you are player {human} ({'X' if human == 1 else 'O'}), "
                  f"the engine is {agent.name}. Type help for commands.", flush=True)
            print(EVALUATION_NOTE, flush=True)
            agent.reset(1)
            finished = HumanGame(game, agent, human, color, start, interactive,
                                 warming).run()
            if not (finished and interactive):
                return 0
            if input(offer).strip().lower() not in ("y", "yes"):
                return 0
            human = 3 - human
    except KeyboardInterrupt:
        print("\ninterrupted: game left unfinished", flush=True)
        return 130
    except EOFError:
        return 0
