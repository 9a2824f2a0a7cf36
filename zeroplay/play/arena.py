"""Matches between agents: many games at once, colours alternating, varied openings.

Games can repeat: a game has finitely many openings of a given length (Connect Four 49 of
two moves, tic-tac-toe one of none), and deterministic agents play the same game from the
same start. A match records every game's moves and counts the distinct games; its interval
treats repeats of one game as a single sample (``MatchResult.independent_games``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from zeroplay.games import Game
from zeroplay.play.agents import Agent
from zeroplay.util.stats import wilson_interval


@dataclass
class MatchResult:
    """Counts from agent A's view, with the Elo difference A - B and its 95% interval.

    ``elo`` is None at a perfect or zero score, where the data give no finite estimate;
    likewise the bound on the open side (``elo_high`` at a perfect score, ``elo_low`` at
    zero). The interval is Wilson's on the score (draws count half), mapped to Elo, so it
    never has zero width and always contains the estimate.

    The counts and the score are over every game played; the interval is over
    ``independent_games``, not ``games``. ``distinct_games`` is the number of different
    game records (colour assignment and every move); a record played ``c_i`` times weighs
    as ``c_i`` games in the score but is one sample, so the interval counts Kish's
    effective number, ``games**2 / sum(c_i**2)``: the distinct count when each is played
    equally often, all games when none repeats. Games that share an opening but then differ
    count as independent. ``distinct_openings`` is None when only counts were given.
    """

    games: int
    wins: int
    draws: int
    losses: int
    score: float
    elo: float | None
    elo_low: float | None
    elo_high: float | None
    distinct_games: int | None = None
    independent_games: float | None = None
    distinct_openings: int | None = None

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def chain_elo(self) -> float:
        """A finite stand-in for ``elo`` (the score held half a game inside its bounds), for
        the chained gating Elo of a run."""
        floor = 0.5 / self.games
        return _elo(min(max(self.score, floor), 1.0 - floor))


def _elo(score: float) -> float | None:
    if score <= 0.0 or score >= 1.0:
        return None
    return -400.0 * math.log10(1.0 / score - 1.0)


def match_result(wins: int, draws: int, losses: int, *,
                 independent_games: float | None = None, distinct_games: int | None = None,
                 distinct_openings: int | None = None) -> MatchResult:
    """Score, Elo and its 95% interval from A's wins, draws and losses.

    Without ``independent_games`` every game counts as an independent sample (and as
    distinct); with it, the interval is that of a match of that many games at this score.
    """
    games = wins + draws + losses
    if games == 0:
        raise ValueError("a match needs at least one game")
    if independent_games is None:
        independent_games = float(games)
    if distinct_games is None:
        distinct_games = games
    score = (wins + 0.5 * draws) / games
    low, high = wilson_interval(score * independent_games, independent_games)
    return MatchResult(games=games, wins=wins, draws=draws, losses=losses, score=score,
                       elo=_elo(score), elo_low=_elo(low), elo_high=_elo(high),
                       distinct_games=distinct_games, independent_games=independent_games,
                       distinct_openings=distinct_openings)


def effective_games(copies: list[int]) -> float:
    """Kish's effective sample size of games played ``copies[i]`` times each:
    ``sum(c)**2 / sum(c**2)``."""
    return sum(copies) ** 2 / sum(c * c for c in copies)


def _signed(elo: float) -> str:
    text = f"{elo:+.0f}"
    return "0" if text in ("+0", "-0") else text


def describe_elo(result: MatchResult) -> str:
    """The Elo difference and its interval in words, open bounds said as such."""
    if result.elo is not None:
        return (f"{_signed(result.elo)} (95% interval {_signed(result.elo_low)} to "
                f"{_signed(result.elo_high)})")
    if result.score >= 1.0:
        return (f"above {_signed(result.elo_low)} (95% lower bound; a perfect score in "
                f"{result.games} games sets no upper bound)")
    return (f"below {_signed(result.elo_high)} (95% upper bound; a zero score in "
            f"{result.games} games sets no lower bound)")


def describe_repeats(result: MatchResult) -> str:
    """How many of the games were distinct and what the interval counted, in words."""
    units = result.independent_games
    if result.distinct_games == result.games and units == result.games:
        return f"all {result.games} games distinct; the interval counts each as independent"
    return (f"{result.distinct_games} distinct games of {result.games}; the interval counts "
            f"{units:.1f} independent games (a repeated game is one sample)")


def plural(count: int, word: str, words: str | None = None) -> str:
    """``1 draw``, ``2 draws``; ``words`` for an irregular plural."""
    return f"{count} {word if count == 1 else words or word + 's'}"


def enumerate_openings(game: Game, plies: int, limit: int) -> list[tuple[int, ...]]:
    """Every distinct sequence of ``plies`` moves from the start (shorter where the game
    ends), in move order, but at most ``limit + 1`` of them: more than ``limit`` says there
    are more than ``limit``."""
    found: list[tuple[int, ...]] = []

    def walk(state: np.ndarray, moves: tuple[int, ...]) -> None:
        if len(found) > limit:
            return
        if len(moves) == plies or game.is_terminal(state):
            found.append(moves)
            return
        for action in game.legal_actions(state):
            walk(game.apply(state, int(action)), (*moves, int(action)))

    walk(game.initial_state(), ())
    return found[:limit + 1]


def opening_moves_for(game: Game, pairs: int, plies: int, longest: int = 12) -> int | None:
    """The fewest opening moves, above ``plies`` and at most ``longest``, that give
    ``pairs`` distinct openings; None when none does."""
    for longer in range(plies + 1, longest + 1):
        if len(enumerate_openings(game, longer, pairs)) >= pairs:
            return longer
    return None


def random_openings(game: Game, count: int, plies: int, rng: np.random.Generator) -> list[list]:
    """``count`` random move sequences of ``plies`` moves, distinct while possible.

    Each is a random legal move after another (so not all sequences are equally likely).
    When the game has no more than ``count`` such openings, every one is used once, in
    random order, before any is used again, and the repeats are spread evenly; nothing
    lengthens them (``play_match``'s caller chooses the length, and the match counts the
    games that repeat).
    """
    every = enumerate_openings(game, plies, count)
    if len(every) <= count:
        order: list[int] = []
        while len(order) < count:
            order.extend(int(i) for i in rng.permutation(len(every)))
        return [list(every[i]) for i in order[:count]]
    openings: list[list[int]] = []
    seen: set[tuple[int, ...]] = set()
    for _ in range(count):
        for _attempt in range(50):
            state, moves = game.initial_state(), []
            for _ply in range(plies):
                if game.is_terminal(state):
                    break
                action = int(rng.choice(game.legal_actions(state)))
                moves.append(action)
                state = game.apply(state, action)
            if tuple(moves) not in seen:
                break
        else:  # rare sequences left: take one of the unused ones (there are always some)
            unused = [opening for opening in every if opening not in seen]
            moves = list(unused[int(rng.integers(len(unused)))])
        seen.add(tuple(moves))
        openings.append(moves)
    return openings


def play_match(
    game: Game,
    agent_a: Agent,
    agent_b: Agent,
    num_games: int,
    opening_plies: int = 0,
    seed: int = 0,
    on_game_end: Callable[[], None] | None = None,
    on_moves: Callable[[int], None] | None = None,
) -> MatchResult:
    """Play ``num_games`` games of A against B, all at once (agents batch their searches).

    Game ``2k`` has A moving first and game ``2k + 1`` has B moving first, both from the same
    random opening of ``opening_plies`` moves (``random_openings``: distinct while the game
    has enough of them, then repeated evenly). Games with the same colours and moves are
    counted once in the interval (``MatchResult``). ``on_game_end()`` is called as each game
    ends and ``on_moves(n)`` after each round of moves (n moves, one per live game).
    """
    rng = np.random.default_rng(seed)
    openings = random_openings(game, (num_games + 1) // 2, opening_plies, rng)
    starts = []
    for index in range(num_games):
        state = game.initial_state()
        for action in openings[index // 2]:
            state = game.apply(state, action)
        starts.append(state)
    a_is_first = np.array([index % 2 == 0 for index in range(num_games)])
    finals, played = play_games(game, agent_a, agent_b, starts,
                                np.where(a_is_first, 1, 2), on_game_end, on_moves)
    wins = draws = losses = 0
    for final, first in zip(finals, a_is_first, strict=True):
        wins, draws, losses = _tally(game, final, first, wins, draws, losses)
    # each game's moves, opening included
    records = [[*openings[index // 2], *played[index]] for index in range(num_games)]
    copies = Counter((bool(first), tuple(moves)) for first, moves in zip(a_is_first, records,
                                                                         strict=True))
    return match_result(wins, draws, losses,
                        independent_games=effective_games(list(copies.values())),
                        distinct_games=len(copies),
                        distinct_openings=len({tuple(o) for o in openings}))


def play_games(
    game: Game,
    agent_a: Agent,
    agent_b: Agent,
    starts: list[np.ndarray],
    a_player: np.ndarray,
    on_game_end: Callable[[], None] | None = None,
    on_moves: Callable[[int], None] | None = None,
) -> tuple[list[np.ndarray], list[list[int]]]:
    """Play a game from each of ``starts`` to its end, all at once: A plays player
    ``a_player[i]`` (1 or 2) in game ``i``, B the other. Returns each game's final state and
    the moves played from its start (none where the start had ended). Both agents are
    ``reset`` for ``len(starts)`` games and observe every move; ``on_game_end()`` is called
    as each game ends and ``on_moves(n)`` after each round of moves (n moves, one per live
    game)."""
    states = list(starts)
    played: list[list[int]] = [[] for _ in states]
    agent_a.reset(len(states))
    agent_b.reset(len(states))
    live = [i for i in range(len(states)) if not game.is_terminal(states[i])]
    while live:
        # A moves in the live games where its player is to move, B in the others.
        a_to_move = [i for i in live if game.to_move(states[i]) == a_player[i]]
        b_to_move = sorted(set(live) - set(a_to_move))
        for mover, slots in ((agent_a, a_to_move), (agent_b, b_to_move)):
            if not slots:
                continue
            idx = np.array(slots)
            actions = mover.act(idx, np.stack([states[i] for i in slots]))
            for i, action in zip(slots, actions, strict=True):
                states[i] = game.apply(states[i], int(action))
                played[i].append(int(action))
            agent_a.observe(idx, actions)
            agent_b.observe(idx, actions)
            if on_moves:
                on_moves(len(slots))
        still = []
        for i in live:
            if game.is_terminal(states[i]):
                if on_game_end:
                    on_game_end()
            else:
                still.append(i)
        live = still
    return states, played


def _tally(game, state, a_is_first, wins, draws, losses):
    winner = game.winner(state)
    if winner == 0:
        return wins, draws + 1, losses
    if (winner == 1) == bool(a_is_first):
        return wins + 1, draws, losses
    return wins, draws, losses + 1
