"""An exact endgame solver for 6x6 Othello (``zeroplay.games.othello6``).

A position's score is the final disc difference for the side to move under perfect play by
both sides: its stones minus the opponent's when the game ends (empty cells count for nobody,
as in the game's rules; the sign is the result: > 0 a win, 0 a draw, < 0 a loss).

The search is a fail-soft negamax with alpha-beta over bitboards (the kernels of
``zeroplay.games.othello6_board``) and a transposition table of lower and upper bounds keyed by the
exact position (both bitboards), which also keeps each position's best move to try first.
With many empty cells moves are ordered fastest-first (fewest replies for the opponent,
corners before the rest); near the end, where ordering costs more than it saves, corners come
first and the squares diagonal to a corner last. ``weak=True`` searches the window [-1, 1]
only and gives the result's sign.

Everything compiled is a module-level ``@njit(cache=True)`` function taking the table arrays
as arguments. numba cannot read the clock, so the search takes a node budget and unwinds
without storing anything once it runs out; ``OthelloSolver.solve`` calls it again with a
fresh budget until it finishes or the time is up, and the table keeps what was proved.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from zeroplay.games import compiled_cache
from zeroplay.games.base import OCCUPIED, ONGOING, STATUS, STONES
from zeroplay.games.othello6_board import (
    BOARD_MASK,
    NUM_ACTIONS,
    NUM_CELLS,
    PASS,
    SIZE,
    board_apply_action,
    board_initial_state,
    board_legal_mask,
    flip_bits,
    move_bits,
    popcount,
    unsigned,
)

compiled_cache.follow_sources(__file__)  # its kernels inline the board's

MAX_SCORE = NUM_CELLS  # no disc difference is larger
INFINITY = MAX_SCORE + 1
ILLEGAL = int(np.iinfo(np.int8).min)  # move_scores entry of an illegal move (sorts last)
MAX_PLY = 2 * NUM_CELLS + 2  # a pass and a placement per empty cell, and some room
BOARD = BOARD_MASK[SIZE]

# With at least this many empties a node looks up and stores its bounds, and orders its moves
# by the opponent's replies; nearer the end the static order is cheaper.
TABLE_MIN_EMPTIES = 6
MOBILITY_ORDER_MIN_EMPTIES = 7


def _cells_mask(names: list[str]) -> np.uint64:
    return np.uint64(sum(1 << ((int(n[1]) - 1) * SIZE + "abcdef".index(n[0])) for n in names))


CORNERS = _cells_mask(["a1", "f1", "a6", "f6"])
X_SQUARES = _cells_mask(["b2", "e2", "b5", "e5"])  # diagonal to a corner: the worst to take
PLAIN_SQUARES = BOARD & ~CORNERS & ~X_SQUARES

# counters[]: nodes searched since the caller reset them, the budget they may reach, and
# whether the search ran out (then nothing it returned is to be trusted).
NODES, BUDGET, STOPPED = 0, 1, 2
UNLIMITED = 1 << 62
LOWER, UPPER, BEST = 0, 1, 2  # columns of the table's int8 part


class Search(NamedTuple):
    """Everything the compiled search writes."""

    keys: np.ndarray  # (2**bits, 2) uint64: the stored position (side to move's, opponent's)
    bounds: np.ndarray  # (2**bits, 3) int8: LOWER, UPPER, BEST move (-1 none)
    counters: np.ndarray  # (3,) int64: NODES, BUDGET, STOPPED
    moves: np.ndarray  # (MAX_PLY, NUM_CELLS) int64: each ply's ordered moves
    order: np.ndarray  # (MAX_PLY, NUM_CELLS) int64: their ordering keys


def make_search(table_bits: int) -> Search:
    slots = 1 << table_bits
    return Search(np.zeros((slots, 2), dtype=np.uint64), np.zeros((slots, 3), dtype=np.int8),
                  np.zeros(3, dtype=np.int64), np.zeros((MAX_PLY, NUM_CELLS), dtype=np.int64),
                  np.zeros((MAX_PLY, NUM_CELLS), dtype=np.int64))


@njit(cache=True, inline="always")
def table_slot(keys, own, opp):
    h = own * np.uint64(0x9E3779B97F4A7C15) ^ opp * np.uint64(0xC2B2AE3D27D4EB4F)
    h ^= h >> np.uint64(31)
    return np.int64(h & np.uint64(keys.shape[0] - 1))


@njit(cache=True, inline="always")
def last_move_score(own, opp, empty):
    """The final score with one empty cell left (the side to move's, who may have to pass)."""
    flips = flip_bits(own, opp, empty, SIZE)
    if flips:
        return popcount(own | flips) + 1 - popcount(opp & ~flips)
    flips = flip_bits(opp, own, empty, SIZE)
    if flips:
        return popcount(own & ~flips) - popcount(opp | flips) - 1
    return popcount(own) - popcount(opp)


@njit(cache=True, inline="always")
def order_moves(own, opp, moves, hint, empties, ply, search_moves, search_order):
    """Write the moves (cells) of ``moves`` into ``search_moves[ply]`` in search order and
    return how many: the table's best move first, then fastest-first or the static order."""
    count = 0
    if empties >= MOBILITY_ORDER_MIN_EMPTIES:
        rest = moves
        while rest:
            move = rest & (~rest + np.uint64(1))
            rest ^= move
            flips = flip_bits(own, opp, move, SIZE)
            replies = popcount(move_bits(opp & ~flips, own | move | flips, SIZE))
            key = replies * 4 - (2 if move & CORNERS else 0) + (2 if move & X_SQUARES else 0)
            cell = popcount(move - np.uint64(1))
            if cell == hint:
                key = -1000
            # insertion sort: the lists are short
            i = count
            while i > 0 and search_order[ply, i - 1] > key:
                search_order[ply, i] = search_order[ply, i - 1]
                search_moves[ply, i] = search_moves[ply, i - 1]
                i -= 1
            search_order[ply, i] = key
            search_moves[ply, i] = cell
            count += 1
        return count
    if hint >= 0:
        search_moves[ply, 0] = hint
        count = 1
        moves &= ~(np.uint64(1) << np.uint64(hint))
    for group in (moves & CORNERS, moves & PLAIN_SQUARES, moves & X_SQUARES):
        while group:
            move = group & (~group + np.uint64(1))
            group ^= move
            search_moves[ply, count] = popcount(move - np.uint64(1))
            count += 1
    return count


# One explicit signature: a recursive kernel cached with several crashed when loaded (exit
# 139; see perft_bits in zeroplay.games.othello6).
@njit("int64(uint64, uint64, int64, int64, int64, uint64[:, ::1], int8[:, ::1], int64[::1], "
      "int64[:, ::1], int64[:, ::1])", cache=True)
def negamax(own, opp, alpha, beta, ply, keys, bounds, counters, search_moves, search_order):
    """The score of the position (``own`` to move) if it lies in (alpha, beta); otherwise a
    bound on it on the same side of the window (fail-soft)."""
    counters[NODES] += 1
    if counters[NODES] > counters[BUDGET]:
        counters[STOPPED] = 1
        return 0
    empty_cells = ~(own | opp) & BOARD
    empties = popcount(empty_cells)
    if empties == 1:
        return last_move_score(own, opp, empty_cells)
    moves = move_bits(own, opp, SIZE)
    if moves == 0:
        if move_bits(opp, own, SIZE) == 0:
            return popcount(own) - popcount(opp)
        return -negamax(opp, own, -beta, -alpha, ply + 1, keys, bounds, counters,
                        search_moves, search_order)
    hint = -1
    slot = -1
    if empties >= TABLE_MIN_EMPTIES:
        slot = table_slot(keys, own, opp)
        if keys[slot, 0] == own and keys[slot, 1] == opp:
            lower, upper = np.int64(bounds[slot, LOWER]), np.int64(bounds[slot, UPPER])
            if lower >= beta:
                return lower
            if upper <= alpha or lower == upper:
                return upper
            alpha, beta = max(alpha, lower), min(beta, upper)
            hint = bounds[slot, BEST]
    count = order_moves(own, opp, moves, hint, empties, ply, search_moves, search_order)
    best, best_cell, low = -INFINITY, -1, alpha
    for i in range(count):
        cell = search_moves[ply, i]
        move = np.uint64(1) << np.uint64(cell)
        flips = flip_bits(own, opp, move, SIZE)
        value = -negamax(opp & ~flips, own | move | flips, -beta, -low, ply + 1, keys, bounds,
                         counters, search_moves, search_order)
        if counters[STOPPED]:
            return 0
        if value > best:
            best, best_cell = value, cell
            if value > low:
                low = value
                if low >= beta:
                    break
    if slot >= 0:
        if keys[slot, 0] == own and keys[slot, 1] == opp:  # keep the other bound proved
            lower, upper = np.int64(bounds[slot, LOWER]), np.int64(bounds[slot, UPPER])
        else:
            lower, upper = -INFINITY, INFINITY
        if best <= alpha:
            upper = min(upper, best)
        elif best >= beta:
            lower = max(lower, best)
        else:
            lower = upper = best
        keys[slot, 0], keys[slot, 1] = own, opp
        bounds[slot, LOWER], bounds[slot, UPPER], bounds[slot, BEST] = lower, upper, best_cell
    return best


@njit(cache=True)
def solve_root(own, opp, weak, keys, bounds, counters, search_moves, search_order):
    """The position's score (its sign if ``weak``); valid if ``counters[STOPPED]`` is 0."""
    window = 1 if weak else INFINITY
    value = negamax(own, opp, -window, window, 0, keys, bounds, counters, search_moves,
                    search_order)
    return max(-1, min(1, value)) if weak else value


@njit(cache=True)
def solve_children(own, opp, weak, scores, keys, bounds, counters, search_moves, search_order):
    """Each legal action's score (for the side to move) into ``scores`` (ILLEGAL elsewhere);
    True if it finished within the budget."""
    window = 1 if weak else INFINITY
    moves = move_bits(own, opp, SIZE)
    scores[:] = ILLEGAL
    if moves == 0:
        value = -negamax(opp, own, -window, window, 1, keys, bounds, counters,
                         search_moves, search_order)
        scores[PASS] = max(-1, min(1, value)) if weak else value
        return counters[STOPPED] == 0
    for cell in range(NUM_CELLS):
        move = np.uint64(1) << np.uint64(cell)
        if moves & move:
            flips = flip_bits(own, opp, move, SIZE)
            value = -negamax(opp & ~flips, own | move | flips, -window, window, 1, keys,
                             bounds, counters, search_moves, search_order)
            if counters[STOPPED]:
                return False
            scores[cell] = max(-1, min(1, value)) if weak else value
    return True


class OthelloSolver:
    """Exact (or win/draw/loss) scores of 6x6 Othello positions: final disc differences for
    the side to move.

    ``state`` is a ``zeroplay.games.othello6`` state; finished positions raise ``ValueError``.
    The table lives as long as the solver, so positions solved one after another share work;
    ``reset()`` empties it. Meant for endgames: ``python -m zeroplay.games.othello6_solver``
    prints the median time at each count of empty cells (16: 0.04 s here, 22: about 4 s; the
    start, 32, is out of reach).
    """

    #: A timed search checks the clock after about this many nodes.
    CHUNK_NODES = 200_000

    def __init__(self, table_bits: int = 20):
        """``table_bits``: the table has ``2**table_bits`` slots of 19 bytes (20: 19 MiB)."""
        self._search = make_search(table_bits)
        self.nodes = 0  # nodes searched by the last call

    def reset(self) -> None:
        """Forget every stored bound."""
        self._search.keys.fill(0)

    def score(self, state: np.ndarray, weak: bool = False) -> int:
        """The score of ``state`` for the side to move (``weak``: its sign)."""
        value, done = self.limited_score(state, seconds=None, weak=weak)
        assert done and value is not None
        return value

    def move_scores(self, state: np.ndarray, weak: bool = False) -> np.ndarray:
        """``int8[NUM_ACTIONS]``: the score, for the side to move, of each legal action (pass
        included when it is the only one), ``ILLEGAL`` (-128, below any score) elsewhere."""
        scores, done = self.solve(state, seconds=None, weak=weak)
        assert done and scores is not None
        return scores

    def limited_score(self, state: np.ndarray, seconds: float | None = 1.0,
                      weak: bool = False, max_nodes: int | None = None
                      ) -> tuple[int | None, bool]:
        """``(score, True)`` if proved within ``seconds`` and ``max_nodes`` (None: no limit),
        else ``(None, False)``."""
        own, opp = _bitboards(state)
        search = self._search
        value = 0

        def step() -> bool:
            nonlocal value
            value = solve_root(own, opp, weak, search.keys, search.bounds, search.counters,
                               search.moves, search.order)
            return search.counters[STOPPED] == 0

        done = self._in_chunks(step, seconds, max_nodes)
        return (int(value), True) if done else (None, False)

    def solve(self, state: np.ndarray, seconds: float | None = 1.0, weak: bool = False,
              max_nodes: int | None = None) -> tuple[np.ndarray | None, bool]:
        """``(move_scores, True)`` if every legal action is solved within ``seconds`` and
        ``max_nodes`` (None: no limit), else ``(None, False)``."""
        own, opp = _bitboards(state)
        search = self._search
        scores = np.empty(NUM_ACTIONS, dtype=np.int64)

        def step() -> bool:
            return solve_children(own, opp, weak, scores, search.keys, search.bounds,
                                  search.counters, search.moves, search.order)

        done = self._in_chunks(step, seconds, max_nodes)
        return (scores.astype(np.int8), True) if done else (None, False)

    def _in_chunks(self, step: Callable[[], bool], seconds: float | None,
                   max_nodes: int | None) -> bool:
        """Run the compiled ``step`` with node budgets until it finishes (True) or a limit
        comes first (False). A stopped search starts again from the root: what it proved is
        in the table, so it goes on about where it stopped."""
        deadline = None if seconds is None else time.perf_counter() + seconds
        nodes_left = UNLIMITED if max_nodes is None else max_nodes
        counters = self._search.counters
        self.nodes = 0
        while True:
            chunk = nodes_left if deadline is None else min(nodes_left, self.CHUNK_NODES)
            counters[:] = (0, chunk, 0)
            done = step()
            used = min(int(counters[NODES]), chunk)
            self.nodes += used
            nodes_left -= used
            if done:
                return True
            if nodes_left <= 0 or (deadline is not None and time.perf_counter() >= deadline):
                return False

class PerfectOthello:
    """6x6 Othello's perfect player (``zeroplay.games.base.PerfectPlayer``) for endgames: the
    solver's disc differences, given ``seconds`` a position with at most ``MAX_EMPTIES``
    empty cells (beyond, None at once: it would not finish)."""

    exhaustive = False  # the opening is out of reach: agents need a fallback
    MAX_EMPTIES = 18  # about 1 s here (python -m zeroplay.games.othello6_solver 18)

    def __init__(self) -> None:
        self._solver: OthelloSolver | None = None  # its 19 MiB table made on first use

    @property
    def solver(self) -> OthelloSolver:
        if self._solver is None:
            self._solver = OthelloSolver()
        return self._solver

    def move_scores(self, state: np.ndarray, seconds: float) -> np.ndarray | None:
        if NUM_CELLS - unsigned(state[OCCUPIED]).bit_count() > self.MAX_EMPTIES:
            return None
        scores, exact = self.solver.solve(state, seconds=seconds)
        return scores.astype(np.int64) if exact else None

    def describe_score(self, state: np.ndarray, score: int) -> str:
        """The result and its final disc difference under perfect play."""
        if score == 0:
            return "a draw"
        discs = f"{abs(score)} disc{'s' if abs(score) != 1 else ''}"
        return f"a win by {discs}" if score > 0 else f"a loss by {discs}"


def _bitboards(state: np.ndarray) -> tuple[np.uint64, np.uint64]:
    """(side to move's stones, opponent's) of an unfinished state."""
    if state[STATUS] != ONGOING:
        raise ValueError("the game is over: there is nothing to solve")
    own, occupied = unsigned(state[STONES]), unsigned(state[OCCUPIED])
    return np.uint64(own), np.uint64(own ^ occupied)


def random_position(rng: np.random.Generator, empties: int) -> np.ndarray:
    """An unfinished position with ``empties`` empty cells from a uniformly random game."""
    legal = np.zeros(NUM_ACTIONS, dtype=np.bool_)
    while True:
        state = board_initial_state(SIZE)
        while (state[STATUS] == ONGOING
               and NUM_CELLS - unsigned(state[OCCUPIED]).bit_count() > empties):
            board_legal_mask(state, legal, SIZE)
            board_apply_action(state, int(rng.choice(np.flatnonzero(legal))), SIZE)
        if state[STATUS] == ONGOING:
            return state


def benchmark(empties: list[int], positions: int = 5, seed: int = 0,
              weak: bool = False) -> None:
    """Print the median time and nodes to score random positions at each count of empties
    (a fresh table for each position)."""
    rng = np.random.default_rng(seed)
    solver = OthelloSolver(table_bits=22)
    solver.score(random_position(rng, 8))  # compile or load the cache outside the timing
    for count in empties:
        seconds, nodes = [], []
        for _ in range(positions):
            state = random_position(rng, count)
            solver.reset()
            started = time.perf_counter()
            solver.score(state, weak=weak)
            seconds.append(time.perf_counter() - started)
            nodes.append(solver.nodes)
        print(f"{count} empties: median {np.median(seconds):.4f} s, "
              f"{np.median(nodes):,.0f} nodes (max {max(seconds):.4f} s) over {positions}",
              flush=True)


if __name__ == "__main__":
    # python -m zeroplay.games.othello6_solver [--weak] [empties ...]
    import sys

    # The kernels of this __main__ copy of the module must not run: compiled here they would
    # share the cache files of the imported module's and crash it (seen: exit 139).
    from zeroplay.games import othello6_solver

    arguments = sys.argv[1:]
    counts = [int(a) for a in arguments if a != "--weak"] or [10, 12, 14, 16]
    othello6_solver.benchmark(counts, weak="--weak" in arguments)
