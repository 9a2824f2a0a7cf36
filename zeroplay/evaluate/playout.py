"""Keeping a result against perfect defence: from labelled positions, the agent (the side to
move) plays the game to its end against the game's perfect player, and we count how often it
kept the labelled outcome.

Mistake rates judge one move a position; this judges a whole game. From a **won** position
the agent keeps the result only by winning (it *converts*); from a **drawn** one by a draw or
better (it *holds*). Lost positions are left out: against perfect defence there is nothing to
keep. Where the perfect player's solver runs out of time and its fallback agent moves
(``PerfectAgent.fallback``), the defence was not perfect: those moves are counted, per game.

All games are played at once through the arena's loop (``zeroplay.play.arena.play_games``),
so a searching agent batches its leaves across them; for a seed the games are the same
(unless the solver's time limit falls differently on a busier machine).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zeroplay.evaluate.mistakes import STAGES, PositionSet
from zeroplay.games import Game
from zeroplay.play.agents import Agent, PerfectAgent, make_agent
from zeroplay.play.arena import play_games
from zeroplay.util.errors import UserError
from zeroplay.util.stats import wilson_interval

WON, DRAWN = 1, 0  # labelled outcomes for the side to move (``PositionSet.outcomes``)


class PlayOutError(UserError):
    """A play-out that cannot be run as asked (the agent is the defender, no perfect player)."""


def select_play_out(positions: PositionSet, stones: tuple[int, int] | None = None,
                    per_outcome: int | None = None) -> PositionSet:
    """The won and drawn positions with ``stones[0]..stones[1]`` stones on the board (None:
    any), at most the first ``per_outcome`` of each outcome (None: all).

    "First" takes the label files in turn: each one's first such position, then each one's
    second, and so on (one file: its order), so that a cap does not fill up from the first
    file alone."""
    count = positions.stones
    inside = np.ones(len(positions), dtype=np.bool_)
    if stones is not None:
        inside = (count >= stones[0]) & (count <= stones[1])
    keep = np.zeros(len(positions), dtype=np.bool_)
    for outcome in (WON, DRAWN):
        members = np.flatnonzero(inside & (positions.outcomes == outcome))
        sets = positions.set_index[members]
        rank = np.zeros(len(members), dtype=np.int64)  # its place among its file's members
        for index in np.unique(sets):
            rank[sets == index] = np.arange(int((sets == index).sum()))
        keep[members[np.lexsort((sets, rank))][:per_outcome]] = True
    return positions.take(np.flatnonzero(keep))


@dataclass(frozen=True)
class KeepCount:
    """Games from ``positions`` positions of one outcome: ``kept`` kept it (won from a won
    position; drew or won from a drawn one), with the mover's wins, draws and losses."""

    positions: int
    kept: int
    wins: int
    draws: int
    losses: int

    @property
    def rate(self) -> float | None:
        return self.kept / self.positions if self.positions else None

    @property
    def interval(self) -> tuple[float, float] | None:
        """Wilson 95% interval of ``rate``."""
        return wilson_interval(self.kept, self.positions) if self.positions else None

    def as_dict(self) -> dict:
        low, high = self.interval or (None, None)
        return {"positions": self.positions, "kept": self.kept, "wins": self.wins,
                "draws": self.draws, "losses": self.losses, "rate": self.rate,
                "rate_low": low, "rate_high": high}


def count_kept(outcome: int, results: np.ndarray) -> KeepCount:
    """The games of ``results`` (the mover's: 1, 0, -1) from positions labelled ``outcome``."""
    kept = results >= 1 if outcome == WON else results >= 0
    return KeepCount(len(results), int(kept.sum()), int((results == 1).sum()),
                     int((results == 0).sum()), int((results == -1).sum()))


@dataclass
class PlayOut:
    """The games an agent played on from ``positions`` against perfect defence.

    ``played[i]`` are the moves from position ``i`` to the end (both sides'), ``results[i]``
    the mover's result (1 win, 0 draw, -1 loss), ``fallback_moves[i]`` the defender's moves in
    that game that its fallback agent chose (the solver ran out of time)."""

    agent: str
    defender: str
    positions: PositionSet
    played: list[list[int]]
    results: np.ndarray
    fallback_moves: np.ndarray
    seconds: float

    def outcome(self, outcome: int) -> KeepCount:
        return count_kept(outcome, self.results[self.positions.outcomes == outcome])

    def stages(self, outcome: int) -> dict[str, KeepCount]:
        of_outcome = self.positions.outcomes == outcome
        stage = self.positions.stages
        return {name: count_kept(outcome, self.results[of_outcome & (stage == index)])
                for index, name in enumerate(STAGES)}

    def sets(self, outcome: int) -> dict[str, KeepCount]:
        """By label file (``PositionSet.set_names``)."""
        of_outcome = self.positions.outcomes == outcome
        source = self.positions.set_index
        return {name: count_kept(outcome, self.results[of_outcome & (source == index)])
                for index, name in enumerate(self.positions.set_names)}

    @property
    def games_with_fallback(self) -> int:
        return int((self.fallback_moves > 0).sum())

    def lines(self) -> list[str]:
        """Each game's whole move sequence (the position's moves, then the play-out), in the
        game's notation: ``Game.play_sequence`` replays it."""
        game = self.positions.game
        return [game.format_sequence([*game.play_sequence(start)[1], *moves])
                for start, moves in zip(self.positions.moves, self.played, strict=True)]

    def as_dict(self) -> dict:
        positions, game = self.positions, self.positions.game
        stage = positions.stages
        games = [{"start": start, "set": positions.set_names[positions.set_index[i]],
                  "stage": STAGES[stage[i]], "stones": int(positions.stones[i]),
                  "outcome": int(positions.outcomes[i]), "result": int(self.results[i]),
                  "moves": game.format_sequence(self.played[i]), "line": line,
                  "fallback_moves": int(self.fallback_moves[i])}
                 for i, (start, line) in enumerate(zip(positions.moves, self.lines(),
                                                       strict=True))]
        by_outcome = {}
        for key, outcome in (("won", WON), ("drawn", DRAWN)):
            by_outcome[key] = {"overall": self.outcome(outcome).as_dict(),
                               "stages": {k: v.as_dict()
                                          for k, v in self.stages(outcome).items()}}
            if len(positions.set_names) > 1:
                by_outcome[key]["sets"] = {k: v.as_dict() for k, v in self.sets(outcome).items()}
        return {"agent": self.agent, "defender": self.defender, "game": game.name,
                "positions_source": positions.description, **by_outcome,
                "fallback_moves": int(self.fallback_moves.sum()),
                "games_with_fallback": self.games_with_fallback,
                "seconds": round(self.seconds, 3), "games": games}


class FallbackCounter(Agent):
    """The perfect defender, counting per game the moves its fallback agent chose."""

    def __init__(self, perfect: PerfectAgent):
        super().__init__(perfect.game)
        self.perfect = perfect
        self.name = perfect.name
        self.fallback_moves = np.zeros(0, dtype=np.int64)

    def reset(self, num_games: int) -> None:
        self.perfect.reset(num_games)
        self.fallback_moves = np.zeros(num_games, dtype=np.int64)

    def act(self, slots: np.ndarray, states: np.ndarray) -> np.ndarray:
        moves, proven = self.perfect.act_proven(states)
        np.add.at(self.fallback_moves, np.asarray(slots)[~proven], 1)
        return moves

    def observe(self, slots: np.ndarray, actions: np.ndarray) -> None:
        self.perfect.observe(slots, actions)


def perfect_defender(game: Game, seed: int | None = None,
                     time_limit: float | None = None) -> PerfectAgent:
    """The game's ``perfect`` agent (``--time``: its solver's seconds a move before its
    fallback plays); ``PlayOutError`` when the game has no perfect player."""
    if game.perfect_player is None:
        raise PlayOutError(f"--play-out needs a perfect player: {game.title} has none")
    agent = make_agent("perfect", game, seed=seed, time_limit=time_limit)
    assert isinstance(agent, PerfectAgent)
    return agent


def play_out(agent: Agent, positions: PositionSet, defender: PerfectAgent | None = None,
             seed: int = 0, time_limit: float | None = None,
             on_game_end: Callable[[], None] | None = None,
             on_moves: Callable[[int], None] | None = None) -> PlayOut:
    """Play every position of ``positions`` (won and drawn ones: ``select_play_out``) to its
    end, ``agent`` moving first, against ``defender`` (default: the game's ``perfect`` agent,
    seeded ``seed + 1``, its solver given ``time_limit`` seconds a move). ``PlayOutError``
    when the agent is the perfect agent itself or a position is lost."""
    game = positions.game
    if isinstance(agent, PerfectAgent):
        raise PlayOutError("--play-out: the agent is 'perfect' itself, which would only play "
                           "against itself; name another agent")
    if (positions.outcomes < 0).any():
        raise PlayOutError("--play-out: lost positions have no result to keep; select won "
                           "and drawn ones (select_play_out)")
    defender = defender or perfect_defender(game, seed + 1, time_limit)
    counter = FallbackCounter(defender)
    start = time.perf_counter()
    movers = np.array([game.to_move(state) for state in positions.states])
    finals, played = play_games(game, agent, counter, list(positions.states), movers,
                                on_game_end, on_moves)
    results = np.array([mover_result(game, final, mover)
                        for final, mover in zip(finals, movers, strict=True)], dtype=np.int64)
    return PlayOut(agent.name, defender.name, positions, played, results,
                   counter.fallback_moves, time.perf_counter() - start)


def mover_result(game: Game, final: np.ndarray, mover: int) -> int:
    """1, 0 or -1: the finished game's result for player ``mover``."""
    winner = game.winner(final)
    return 0 if winner == 0 else (1 if winner == mover else -1)

