"""``zeroplay play --human``: a game against the engine in the terminal."""

from __future__ import annotations

import argparse
import contextlib
import copy
import os
import sys
import threading
import time

import numpy as np

from games import Game, IllegalMoveError, get_game
from zeroplay.agents import Agent, Analysis, PerfectAgent, SearchAgent
from zeroplay.commands import agent_from_args
from zeroplay.errors import UserError

EVALUATION_NOTE = ("Evaluations: -1.00 lost, 0.00 even, +1.00 won, for the side named; "
                   "'proven' marks a result the search proved.")

HELP = """Commands:
  {moves}   play that move
  undo    take back your last move (and the engine's reply)
  hint    ask the engine what it would play for you
  help    show this text
  quit    leave the game
""" + EVALUATION_NOTE

ECHO_LIMIT = 40  # characters of a bad line repeated back
HINT_SECONDS = 0.5  # the solver's time for a hint before the engine's search answers


def describe_score(game: Game, state: np.ndarray, score: int) -> str:
    """A solver score for the side to move in words: win, draw or loss, and how soon."""
    if score == 0:
        return "a draw"
    if game.name != "connect4":
        return "a win" if score > 0 else "a loss"
    # Pons' scores: the winner completes four with its (22 - |score|)th stone.
    ply = int(state[2])
    if score > 0:
        moves = 22 - score - ply // 2
        return f"a win in {moves} move{'s' if moves != 1 else ''}"
    moves = 22 + score - (ply + 1) // 2
    return f"a loss in {moves} of the opponent's move{'s' if moves != 1 else ''}"


def _use_color(args: argparse.Namespace) -> bool:
    if args.no_color or os.environ.get("NO_COLOR") or os.environ.get("TERM") == "dumb":
        return False
    return sys.stdout.isatty()


def format_value(value: float, proven: bool) -> str:
    """A value to two decimals, never ``-0.00``; proven results say so."""
    text = f"{value:+.2f}"
    if text in ("+0.00", "-0.00"):
        text = "0.00"
    return f"{text} (proven)" if proven else text


def short(line: str) -> str:
    """A user's line for an error message, cut to ``ECHO_LIMIT`` characters."""
    line = line.strip()
    return repr(line) if len(line) <= ECHO_LIMIT else repr(line[:ECHO_LIMIT]) + "..."


class HumanGame:
    """One game in the terminal, from ``start`` (a position) to the end or to ``quit``."""

    def __init__(self, game: Game, agent: Agent, human_player: int, color: bool,
                 start: np.ndarray, interactive: bool):
        self.game = game
        self.agent = agent
        self.human_player = human_player
        self.color = color
        self.interactive = interactive  # a person at a terminal, not piped input
        self.start = start
        self.history: list[int] = []
        self.state = start.copy()
        self.last_cell: int | None = None
        self._solver: PerfectAgent | None = None

    def say(self, text: str = "") -> None:
        print(text, flush=True)

    def show(self) -> None:
        line = self.game.winning_line(self.state)
        self.say(self.game.render(self.state, color=self.color, last=self.last_cell,
                                  line=line))

    def play(self, action: int) -> None:
        self.last_cell = self.game.landing_cell(self.state, action)
        self.agent.observe(np.array([0]), np.array([action]))
        self.state = self.game.apply(self.state, action)
        self.history.append(action)

    def replay(self) -> None:
        self.state = self.start.copy()
        self.last_cell = None
        for action in self.history:
            self.last_cell = self.game.landing_cell(self.state, action)
            self.state = self.game.apply(self.state, action)
        self.agent.reset(1)

    # ---- the engine's turn ------------------------------------------------------------------
    def think(self) -> Analysis:
        """The agent's analysis, with a thinking line (and progress) on a terminal."""
        if not self.interactive:
            return self.agent.analyze(self.state)
        print("engine is thinking...", end="", flush=True)
        started = time.perf_counter()

        def progress(fraction: float) -> None:
            if time.perf_counter() - started > 0.5:  # long searches show how far they are
                print(f"\rengine is thinking... {fraction:.0%}", end="", flush=True)

        try:
            return self.agent.analyze(self.state, progress=progress)
        finally:
            print("\r\033[K", end="", flush=True)  # clear the line

    def engine_move(self) -> None:
        start = time.perf_counter()
        analysis = self.think()
        seconds = time.perf_counter() - start
        self.play(analysis.best)
        details = []
        if analysis.value is not None:
            details.append(f"evaluation {format_value(analysis.value, analysis.proven)} "
                           f"for the engine")
        if analysis.visits is not None and analysis.simulations is not None:
            total = int(analysis.visits.sum())
            reused = total - analysis.simulations
            details.append(f"{analysis.simulations} simulations"
                           + (f" + {reused} kept from earlier moves" if reused > 0 else ""))
        details.append(f"{seconds:.2f} s")
        self.say(f"engine plays {self.game.format_move(analysis.best)} ({', '.join(details)})")

    # ---- the human's turn -------------------------------------------------------------------
    def read(self, prompt: str) -> str | None:
        try:
            line = input(prompt)
        except EOFError:
            return None
        if not self.interactive:
            print(line.strip()[:ECHO_LIMIT], flush=True)  # a piped transcript reads as a game
        return line

    def human_turn(self) -> bool:
        """Read commands until a move is played; False when the session ends."""
        while True:
            # Recomputed after every command: undo changes the position.
            legal = self.game.legal_actions(self.state)
            choices = ", ".join(self.game.format_move(a) for a in legal)
            line = self.read(f"your move ({choices}; or help): ")
            if line is None:
                self.say("\nend of input: game left unfinished")
                return False
            command = line.strip().lower()
            if not command:
                continue
            if command in ("quit", "exit", "q"):
                self.say("bye")
                return False
            if command in ("help", "?", "h"):
                self.say(HELP.format(moves=f"{choices}".ljust(6)))
                continue
            if command == "undo":
                if self.undo():
                    self.show()
                continue
            if command == "hint":
                self.hint()
                continue
            try:
                action = self.game.parse_move(command)
            except IllegalMoveError:
                if command.isdigit():
                    self.say(f"there is no move {command[:ECHO_LIMIT]}: choose one of {choices}")
                else:
                    self.say(f"{short(line)} is not a move or a command; type help")
                continue
            if action not in legal:
                self.say(f"{self.game.format_move(action)} is not legal here: "
                         f"{self.game.illegal_reason}")
                continue
            self.play(action)
            return True

    def hint(self) -> None:
        """The solver's best move where it proves one quickly, else the engine's choice."""
        solver = self.solver()
        scores = solver.move_scores(self.state) if solver else None
        if scores is not None:
            best = int(np.argmax(scores))  # the best score; ties: the lowest-numbered move
            self.say(f"hint: {self.game.format_move(best)} "
                     f"({describe_score(self.game, self.state, int(scores[best]))}, proven)")
            return
        analysis = self.agent.analyze(self.state)
        hint = f"hint: {self.game.format_move(analysis.best)}"
        if analysis.value is not None:
            hint += f" (evaluation {format_value(analysis.value, analysis.proven)} for you)"
        self.say(hint)

    def solver(self) -> PerfectAgent | None:
        """A perfect agent with a short time limit and no fallback, for hints."""
        if self._solver is None and self.game.name in ("tictactoe", "connect4"):
            self._solver = PerfectAgent(self.game, seed=0, seconds=HINT_SECONDS)
        return self._solver

    def undo(self) -> bool:
        # Take back moves until it is the human's turn again with one human move removed.
        first_player = self.game.to_move(self.start)
        human_moves = [i for i in range(len(self.history))
                       if (first_player if i % 2 == 0 else 3 - first_player)
                       == self.human_player]
        if not human_moves:
            self.say("nothing to undo")
            return False
        del self.history[human_moves[-1]:]
        self.replay()
        self.say("took back your last move")
        return True

    # ---- the game ---------------------------------------------------------------------------
    def game_over(self) -> bool:
        if not self.game.is_terminal(self.state):
            return False
        self.show()
        winner = self.game.winner(self.state)
        line = self.game.winning_line(self.state)
        if line and not self.color:
            cells = ", ".join(self.game.format_cell(cell) for cell in line)
            self.say(f"winning line: {cells}")
        if winner == 0:
            self.say("Game over: a draw.")
        elif winner == self.human_player:
            self.say(f"Game over: you win (player {winner}).")
        else:
            self.say(f"Game over: the engine wins (player {winner}).")
        return True

    def run(self) -> bool:
        """Play to the end; False when the human left (quit or end of input)."""
        self.show()
        while not self.game_over():
            if self.game.to_move(self.state) == self.human_player:
                if not self.human_turn():
                    return False
                if self.game.is_terminal(self.state):
                    continue
                self.show()
            else:
                self.engine_move()
                if not self.game.is_terminal(self.state):
                    self.show()
        return True


def start_warm_up(agent: Agent) -> threading.Thread | None:
    """Compile (or load from numba's cache) the engine's search in a background thread, so
    that it is ready, or nearly, when the player has chosen a first move; None when the
    engine does not search."""
    engine = agent.fallback if isinstance(agent, PerfectAgent) else agent
    if not isinstance(engine, SearchAgent):
        return None
    from zeroplay.searcher import warm_up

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


def _start_position(game: Game, moves: str | None) -> np.ndarray:
    if not moves:
        return game.initial_state()
    try:
        state, _ = game.play_sequence(moves)
    except IllegalMoveError as error:
        raise UserError(f"--position {short(moves)}: {error}") from None
    if game.is_terminal(state):
        raise UserError(f"--position {short(moves)}: the game is already over")
    return state


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    agent = agent_from_args(args.agent, game, args, args.seed)
    start = _start_position(game, args.position)
    start_warm_up(agent)
    human = 1 if args.human_first else 2
    interactive = sys.stdin.isatty()
    color = _use_color(args)
    try:
        while True:
            print(f"{game.name}: you are player {human} ({'X' if human == 1 else 'O'}), "
                  f"the engine is {agent.name}. Type help for commands.", flush=True)
            print(EVALUATION_NOTE, flush=True)
            agent.reset(1)
            finished = HumanGame(game, agent, human, color, start, interactive).run()
            if not (finished and interactive):
                return 0
            again = input("Another game, colours swapped? [y/N] ").strip().lower()
            if again not in ("y", "yes"):
                return 0
            human = 3 - human
    except KeyboardInterrupt:
        print("\ninterrupted: game left unfinished", flush=True)
        return 130
    except EOFError:
        return 0
