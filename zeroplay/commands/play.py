"""``zeroplay play --human``: a game against the engine in the terminal."""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from games import Game, IllegalMoveError, get_game
from zeroplay.agents import Agent, make_agent

HELP = """Commands:
  {moves}   play that move
  undo    take back your last move (and the engine's reply)
  hint    ask the engine what it would play for you
  help    show this text
  quit    leave the game"""


def _use_color(args: argparse.Namespace) -> bool:
    if args.no_color or os.environ.get("NO_COLOR") or os.environ.get("TERM") == "dumb":
        return False
    return sys.stdout.isatty()


class HumanGame:
    def __init__(self, game: Game, agent: Agent, human_player: int, color: bool):
        self.game = game
        self.agent = agent
        self.human_player = human_player
        self.color = color
        self.history: list[int] = []
        self.state = game.initial_state()

    def say(self, text: str = "") -> None:
        print(text, flush=True)

    def show(self) -> None:
        self.say(self.game.render(self.state, color=self.color))

    def replay(self) -> None:
        self.state = self.game.initial_state()
        for action in self.history:
            self.state = self.game.apply(self.state, action)
        self.agent.reset(1)

    def engine_move(self) -> None:
        start = time.perf_counter()
        analysis = self.agent.analyze(self.state)
        seconds = time.perf_counter() - start
        action = analysis.best
        self.agent.observe(np.array([0]), np.array([action]))
        self.state = self.game.apply(self.state, action)
        self.history.append(action)
        details = []
        if analysis.value is not None:
            details.append(f"evaluation {analysis.value:+.2f} for the engine")
        if analysis.visits is not None:
            details.append(f"{int(analysis.visits.sum())} visits")
        details.append(f"{seconds:.2f} s")
        self.say(f"engine plays {self.game.format_move(action)} ({', '.join(details)})")

    def game_over(self) -> bool:
        if not self.game.is_terminal(self.state):
            return False
        self.show()
        winner = self.game.winner(self.state)
        if winner == 0:
            self.say("Game over: a draw.")
        elif winner == self.human_player:
            self.say(f"Game over: you win (player {winner}).")
        else:
            self.say(f"Game over: the engine wins (player {winner}).")
        return True

    def human_turn(self) -> bool:
        """Read commands until a move is played; False when the session ends."""
        legal = self.game.legal_actions(self.state)
        choices = ", ".join(self.game.format_move(a) for a in legal)
        while True:
            try:
                line = input(f"your move ({choices}; or help): ")
            except EOFError:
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
                analysis = self.agent.analyze(self.state)
                hint = f"hint: {self.game.format_move(analysis.best)}"
                if analysis.value is not None:
                    hint += f" (evaluation {analysis.value:+.2f} for you)"
                self.say(hint)
                continue
            try:
                action = self.game.parse_move(command)
            except IllegalMoveError:
                if command.isdigit():
                    self.say(f"there is no move {command}: choose one of {choices}")
                else:
                    self.say(f"{line.strip()!r} is not a move or a command; type help")
                continue
            if action not in legal:
                self.say(f"{self.game.format_move(action)} is not legal here: "
                         f"{self.game.illegal_reason}")
                continue
            self.agent.observe(np.array([0]), np.array([action]))
            self.state = self.game.apply(self.state, action)
            self.history.append(action)
            return True

    def undo(self) -> bool:
        # Take back moves until it is the human's turn again with one human move removed.
        human_moves = [i for i in range(len(self.history)) if i % 2 == self.human_player - 1]
        if not human_moves:
            self.say("nothing to undo")
            return False
        del self.history[human_moves[-1]:]
        self.replay()
        self.say("took back your last move")
        return True

    def run(self) -> None:
        self.show()
        while not self.game_over():
            if self.game.to_move(self.state) == self.human_player:
                if not self.human_turn():
                    return
                if self.game.is_terminal(self.state):
                    continue
                self.show()
            else:
                self.engine_move()
                if not self.game.is_terminal(self.state):
                    self.show()


def run(args: argparse.Namespace) -> int:
    game = get_game(args.game)
    agent = make_agent(args.agent, game, seed=args.seed, simulations=args.sims,
                       rollout_weight=args.rollout_weight)
    human = 1 if args.human_first else 2
    print(f"{game.name}: you are player {human} ({'X' if human == 1 else 'O'}), "
          f"the engine is {agent.name}. Type help for commands.", flush=True)
    try:
        HumanGame(game, agent, human, _use_color(args)).run()
    except KeyboardInterrupt:
        print("\ninterrupted: game left unfinished", flush=True)
        return 130
    return 0
