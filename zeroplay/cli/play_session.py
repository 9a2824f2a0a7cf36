"""One game of ``zeroplay play`` in the terminal: the board, the engine's turns and the
player's commands (moves, undo and redo, the move list, game records, hints)."""

from __future__ import annotations

import json
import threading
import time

import numpy as np

from zeroplay.games import Game, IllegalMoveError
from zeroplay.play.agents import Agent, Analysis, PerfectAgent, SearchAgent

EVALUATION_NOTE = ("Evaluations: -1.00 lost, 0.00 even, +1.00 won, for the side named; "
                   "'proven' marks a result the search proved.")

HELP = """Commands:
  {moves}   play that move ({move_help})
  undo        take back your last move (and the engine's reply)
  redo        play again the moves undo took back
  moves       the moves so far, in the game's notation
  hint        the engine's top candidate moves for you: each one's share of the search's
              visits and its value (and the solver's exact result, where the game has one)
  save FILE   write the game record to FILE: JSON with the game, the starting position
              (--position), the moves in notation and the result
  load FILE   go on from the game record in FILE (as save writes it)
  help        show this text
  quit        leave the game
""" + EVALUATION_NOTE

ECHO_LIMIT = 40  # characters of a bad line repeated back
HINT_SECONDS = 0.5  # the solver's time for a hint before the engine's search answers
HINT_CANDIDATES = 5  # the most moves a hint lists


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


def searching_agent(agent: Agent) -> SearchAgent | None:
    """The tree search that plays for ``agent``: itself, or a perfect agent's fallback."""
    engine = agent.fallback if isinstance(agent, PerfectAgent) else agent
    return engine if isinstance(engine, SearchAgent) else None


class RecordError(ValueError):
    """A game record that cannot be loaded (the message says why, in words)."""


def result_text(game: Game, state: np.ndarray) -> str:
    winner = game.winner(state)
    if winner is None:
        return "unfinished"
    return "draw" if winner == 0 else f"player {winner} wins"


class HumanGame:
    """One game in the terminal, from ``start_actions`` (``--position``) to the end or to
    ``quit``."""

    def __init__(self, game: Game, agent: Agent, human_player: int, color: bool,
                 start_actions: list[int], interactive: bool,
                 warming: threading.Thread | None = None):
        self.game = game
        self.agent = agent
        self.human_player = human_player
        self.color = color
        self.interactive = interactive  # a person at a terminal, not piped input
        self.start_actions = list(start_actions)
        self.history: list[int] = []  # the moves played since the start
        self.undone: list[list[int]] = []  # what each undo took back, for redo (last: next)
        self.state = self.start_state()
        self.last_cell: int | None = None
        self._solver: PerfectAgent | None = None
        self.warming = warming  # the background compile of the engine's search, if any

    def start_state(self) -> np.ndarray:
        state = self.game.initial_state()
        for action in self.start_actions:
            state = self.game.apply(state, action)
        return state

    def say(self, text: str = "") -> None:
        print(text, flush=True)

    def show(self) -> None:
        line = self.game.winning_line(self.state)
        self.say(self.game.render(self.state, color=self.color, last=self.last_cell,
                                  line=line))

    def play(self, action: int) -> None:
        self.last_cell = self.game.landing_cell(self.state, action)  # None: a pass
        self.agent.observe(np.array([0]), np.array([action]))
        self.state = self.game.apply(self.state, action)
        self.history.append(action)

    def replay(self) -> None:
        self.state = self.start_state()
        self.last_cell = None
        for action in self.history:
            self.last_cell = self.game.landing_cell(self.state, action)
            self.state = self.game.apply(self.state, action)
        self.agent.reset(1)

    def mover(self, index: int) -> int:
        """The player who made move ``index`` of ``history``."""
        first = self.game.to_move(self.start_state())
        return first if index % 2 == 0 else 3 - first

    def humans_turn(self) -> bool:
        return (not self.game.is_terminal(self.state)
                and self.game.to_move(self.state) == self.human_player)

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
        """Read commands until it is no longer the human's turn (a move played, or a record
        loaded or a redo that leaves the engine to move); False when the session ends."""
        while self.humans_turn():
            # Recomputed after every command: undo changes the position.
            legal = self.game.legal_actions(self.state)
            choices = ", ".join(self.game.format_move(a) for a in legal)
            line = self.read(f"your move ({choices}; or help): ")
            if line is None:
                self.say("\nend of input: game left unfinished")
                return False
            command, _, argument = line.strip().partition(" ")
            command, argument = command.lower(), argument.strip()
            if not command:
                continue
            if command in ("quit", "exit", "q"):
                self.say("bye")
                return False
            if command in ("help", "?", "h"):
                self.say(HELP.format(moves=f"{choices}".ljust(8),
                                     move_help=self.game.move_help))
            elif command in ("undo", "redo"):
                if (self.undo() if command == "undo" else self.redo()) and self.humans_turn():
                    self.show()
            elif command == "moves":
                self.say(self.move_list())
            elif command == "hint":
                self.hint()
            elif command in ("save", "load"):
                if not argument:
                    self.say(f"{command} needs a file name: {command} FILE")
                elif command == "save":
                    self.save(argument)
                elif self.load(argument) and self.humans_turn():
                    self.show()
            else:
                self.try_move(line, legal, choices)
        return True

    def try_move(self, line: str, legal: list[int], choices: str) -> None:
        command = line.strip().lower()
        try:
            action = self.game.parse_move(command)
        except IllegalMoveError:
            if command.isdigit():
                self.say(f"there is no move {command[:ECHO_LIMIT]}: choose one of {choices}")
            else:
                self.say(f"{short(line)} is not a move or a command; type help")
            return
        if action not in legal:
            self.say(f"{self.game.format_move(action)} is not legal here: "
                     f"{self.game.illegal_reason}")
            return
        self.undone.clear()  # a new move: what was undone is no longer a redo
        self.play(action)

    # ---- commands ---------------------------------------------------------------------------
    def describe_moves(self, verb: str, moves: list[int], first_index: int,
                       yours: str = "your move") -> str:
        """``verb`` with the human's and the engine's moves among ``moves`` named."""
        parts = []
        for offset, action in enumerate(moves):
            whose = (yours if self.mover(first_index + offset) == self.human_player
                     else "the engine's reply")
            parts.append(f"{whose} {self.game.format_move(action)}")
        return f"{verb} {' and '.join(parts)}"

    def undo(self) -> bool:
        # Take back moves until it is the human's turn again with one human move removed.
        human_moves = [i for i in range(len(self.history))
                       if self.mover(i) == self.human_player]
        if not human_moves:
            self.say("nothing to undo: no move of yours has been played")
            return False
        first = human_moves[-1]
        taken = self.history[first:]
        del self.history[first:]
        self.undone.append(taken)
        self.replay()
        self.say(self.describe_moves("took back", taken, first, yours="your last move"))
        return True

    def redo(self) -> bool:
        if not self.undone:
            self.say("nothing to redo")
            return False
        moves = self.undone.pop()
        first = len(self.history)
        for action in moves:
            self.play(action)
        self.say(self.describe_moves("redid", moves, first))
        return True

    def move_list(self) -> str:
        moves = [self.game.format_move(a) for a in self.start_actions + self.history]
        if not moves:
            return "moves: none yet"
        text = f"moves: {' '.join(moves)}"
        if self.start_actions:
            count = len(self.start_actions)
            text += f" (the first{f' {count}' if count > 1 else ''} from the start position)"
        return text

    def record(self) -> dict:
        return {"game": self.game.name,
                "position": self.game.format_sequence(self.start_actions),
                "moves": [self.game.format_move(a) for a in self.history],
                "result": result_text(self.game, self.state)}

    def save(self, path: str) -> None:
        try:
            with open(path, "w") as file:
                json.dump(self.record(), file, indent=1)
                file.write("\n")
        except OSError as error:
            self.say(f"cannot save {path}: {error.strerror or error}")
            return
        self.say(f"saved the game to {path}")

    def read_record(self, path: str) -> tuple[list[int], list[int]]:
        """The start actions and the moves of the game record at ``path``."""
        try:
            with open(path) as file:
                record = json.load(file)
        except FileNotFoundError:
            raise RecordError("no such file") from None
        except (OSError, UnicodeDecodeError) as error:
            raise RecordError(getattr(error, "strerror", None) or str(error)) from None
        except json.JSONDecodeError as error:
            raise RecordError(f"not a game record (bad JSON: {error.msg})") from None
        if not isinstance(record, dict) or not isinstance(record.get("moves"), list):
            raise RecordError("not a game record (no list of moves)")
        if record.get("game") != self.game.name:
            raise RecordError(f"a {record.get('game')} game, not {self.game.name}")
        try:
            _, start = self.game.play_sequence(str(record.get("position") or ""))
        except IllegalMoveError as error:
            raise RecordError(f"position: {error}") from None
        state = self.game.initial_state()
        for action in start:
            state = self.game.apply(state, action)
        moves = []
        for number, text in enumerate(record["moves"], 1):
            try:
                action = self.game.parse_move(str(text))
                state = self.game.apply(state, action)
            except IllegalMoveError as error:
                raise RecordError(f"move {number} ({str(text)[:ECHO_LIMIT]}): "
                                  f"{error}") from None
            moves.append(action)
        return start, moves

    def load(self, path: str) -> bool:
        try:
            start, moves = self.read_record(path)
        except RecordError as error:
            self.say(f"cannot load {path}: {error}")
            return False
        self.start_actions, self.history, self.undone = start, moves, []
        self.replay()
        if self.game.is_terminal(self.state):
            turn = "the game is over"
        else:
            turn = "your turn" if self.humans_turn() else "the engine's turn"
        self.say(f"loaded {path}: {len(moves)} move{'s' if len(moves) != 1 else ''}, {turn}")
        return True

    def hint(self) -> None:
        """The best move (the solver's, where it proves one quickly), then the engine's top
        candidates with their visit shares and values, and the solver's scores."""
        if self.warming is not None:  # the solver's short time limit must not go on compiling
            self.warming.join()
        solver = self.solver()
        scores = solver.move_scores(self.state) if solver else None
        engine = searching_agent(self.agent)
        analysis = (engine or self.agent).analyze(self.state)
        if scores is not None:
            best = int(np.argmax(scores))  # the best score; ties: the lowest-numbered move
            self.say(f"hint: {self.game.format_move(best)} "
                     f"({solver.player.describe_score(self.state, int(scores[best]))}, proven)")
        else:
            hint = f"hint: {self.game.format_move(analysis.best)}"
            if analysis.value is not None:
                hint += f" (evaluation {format_value(analysis.value, analysis.proven)} for you)"
            self.say(hint)
        if engine is None or analysis.visits is None:
            return
        visits, values = analysis.visits, analysis.move_values
        total = max(1, int(visits.sum()))
        ranked = [int(a) for a in np.argsort(-visits, kind="stable") if visits[a] > 0]
        self.say(f"the engine's candidates ({engine.name}; values for you):")
        for action in ranked[:HINT_CANDIDATES]:
            row = (f"  {self.game.format_move(action):<4} {visits[action] / total:4.0%} of visits"
                   f"  value {format_value(float(values[action]), False)}")
            if scores is not None:
                row += f"  solver: {solver.player.describe_score(self.state, int(scores[action]))}"
            self.say(row)

    def solver(self) -> PerfectAgent | None:
        """A perfect agent with a short time limit and no fallback, for hints."""
        if self._solver is None and self.game.perfect_player is not None:
            self._solver = PerfectAgent(self.game, seed=0, seconds=HINT_SECONDS)
        return self._solver

    # ---- the game ---------------------------------------------------------------------------
    def game_over(self) -> bool:
        if not self.game.is_terminal(self.state):
            return False
        self.show()
        winner = self.game.winner(self.state)
        line = self.game.winning_line(self.state) if self.game.has_winning_line else []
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
            if self.humans_turn():
                if not self.human_turn():
                    return False
                if not self.game.is_terminal(self.state):
                    self.show()
            else:
                self.engine_move()
                if not self.game.is_terminal(self.state):
                    self.show()
        return True
