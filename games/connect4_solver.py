"""An exact Connect Four solver in the style of Pascal Pons' (http://blog.gamesolver.org).

Scores follow Pons' convention, from the view of the side to move: a win scores ``22 - k``
where ``k`` is the number of stones the winner has played when it completes four (18 for a
win with the 4th stone, 1 with the 21st), a loss scores ``-(22 - k)`` with ``k`` counted for
the opponent, a draw 0.

The search is a negamax with alpha-beta over bitboards (the layout of ``zeroplay.games.connect4``),
run as a series of null-window probes that narrow ``[lo, hi]`` around the score (Pons' part
8). It prunes moves that lose at once (playing below an opponent's threat, or leaving a
second threat unanswered), orders moves by the number of threats they create, centre first
on ties, and keeps upper and lower bounds in a transposition table shared by a position and
its mirror image.

Everything compiled is a module-level ``@njit(cache=True)`` function taking the table arrays
as arguments (numba's cache stays valid across processes). Numba cannot read the clock, so
the search takes a node budget and stops when it runs out without storing anything it has not
proved; ``Connect4Solver`` calls it in short chunks and checks the time in between, keeping the
narrowed window and the table from one chunk to the next.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from zeroplay.games import compiled_cache
from zeroplay.games.base import OCCUPIED, ONGOING, PLY, STATUS, STONES
from zeroplay.games.connect4_board import COLUMN_BITS, HEIGHT, WIDTH

compiled_cache.follow_sources(__file__)  # its kernels inline the board geometry

CELLS = WIDTH * HEIGHT
MIN_SCORE = -(CELLS // 2) + 3  # -18: the opponent wins with its 4th stone
MAX_SCORE = (CELLS + 1) // 2 - 3  # 18: we win with our 4th stone

BOTTOM_MASK = sum(1 << (col * COLUMN_BITS) for col in range(WIDTH))
BOARD_MASK = BOTTOM_MASK * ((1 << HEIGHT) - 1)
COLUMN_MASK = (1 << HEIGHT) - 1  # one column's cells, shifted by col * COLUMN_BITS
FIELD_MASK = (1 << COLUMN_BITS) - 1  # one column's bits of a key, sentinel included
CENTRE_FIRST = (3, 2, 4, 1, 5, 0, 6)  # ties in move ordering go to the centre
# ``CENTRE_FIRST`` read backwards: moves are inserted in this order and equal scores keep
# insertion order, so the last inserted (the centre) is tried first, as in Pons' MoveSorter.
INSERTION_ORDER = CENTRE_FIRST[::-1]

# A bound is stored as one byte: 0 = empty; an upper bound u as u - MIN_SCORE + 1 (1..37), a
# lower bound l as l - MIN_SCORE + 1 + BOUND_SPAN (38..74).
BOUND_SPAN = MAX_SCORE - MIN_SCORE + 1
BOUND_BITS = 7
KEY_BITS = WIDTH * COLUMN_BITS  # a position key fits in 49 bits
KEY_MASK = (1 << KEY_BITS) - 1
# Multiplying by an odd number and x ^= x >> s both permute the 49-bit keys, so a slot (the
# hash's low bits) and a check (its bits from MIN_TABLE_BITS up) still name the key exactly.
# Check and bound share one uint32 table entry: one cache miss per probe.
HASH_MULTIPLIER = 0x1_5A4E_35D2_C3B1 | 1
HASH_FOLD = 25
MIN_TABLE_BITS = KEY_BITS + BOUND_BITS - 32  # 24: 25 check bits and 7 bound bits
MAX_TABLE_BITS = 32

# counters[]: nodes searched since the caller reset them, and the budget they may reach.
NODES, BUDGET = 0, 1
UNLIMITED = 1 << 62
MIN_CHUNK_NODES = 1000

FULL_COLUMN = int(np.iinfo(np.int8).min)  # move_scores entry of a full column (sorts last)
TOP_CELLS = np.arange(WIDTH) * COLUMN_BITS + HEIGHT - 1  # bit of each column's top cell


class Search(NamedTuple):
    """Everything the compiled search writes: the transposition table, its counters and the
    move-ordering scratch rows (one per ply, so recursion needs no allocation)."""

    table: np.ndarray  # (2**bits,) uint32: check << BOUND_BITS | bound, 0 when empty
    counters: np.ndarray  # (2,) int64: NODES, BUDGET
    ordered_moves: np.ndarray  # (CELLS, WIDTH) int64
    ordered_scores: np.ndarray  # (CELLS, WIDTH) int64


def make_search(table_bits: int) -> Search:
    if not MIN_TABLE_BITS <= table_bits <= MAX_TABLE_BITS:
        raise ValueError(
            f"table_bits must be {MIN_TABLE_BITS}..{MAX_TABLE_BITS}, got {table_bits}"
        )
    return Search(
        table=np.zeros(1 << table_bits, dtype=np.uint32),
        counters=np.zeros(2, dtype=np.int64),
        ordered_moves=np.zeros((CELLS, WIDTH), dtype=np.int64),
        ordered_scores=np.zeros((CELLS, WIDTH), dtype=np.int64),
    )


# ---- bitboards ------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def winning_cells(stones, mask):
    """Empty cells where ``stones`` would complete four (reachable now or not)."""
    # vertical: three stones right below
    r = (stones << 1) & (stones << 2) & (stones << 3)
    # horizontal and the two diagonals: shift by 7, 6 and 8 bits per column step
    for shift in (COLUMN_BITS, COLUMN_BITS - 1, COLUMN_BITS + 1):
        pair = (stones << shift) & (stones << (2 * shift))
        r |= pair & (stones << (3 * shift))
        r |= pair & (stones >> shift)
        pair = (stones >> shift) & (stones >> (2 * shift))
        r |= pair & (stones << shift)
        r |= pair & (stones >> (3 * shift))
    return r & (BOARD_MASK ^ mask)


@njit(cache=True, inline="always")
def playable_cells(mask):
    """The cell each non-full column would take next."""
    return (mask + BOTTOM_MASK) & BOARD_MASK


@njit(cache=True, inline="always")
def can_win_next(stones, mask) -> bool:
    return (winning_cells(stones, mask) & playable_cells(mask)) != 0


@njit(cache=True, inline="always")
def non_losing_moves(stones, mask):
    """Playable cells that do not let the opponent win at once (assumes we cannot win now).

    A single opponent threat on a playable cell must be blocked; two cannot; and a move right
    below an opponent's threat hands it over.
    """
    possible = playable_cells(mask)
    opponent_wins = winning_cells(stones ^ mask, mask)
    forced = possible & opponent_wins
    if forced:
        if forced & (forced - 1):
            return 0
        possible = forced
    return possible & ~(opponent_wins >> 1)


@njit(cache=True, inline="always")
def count_bits(x) -> int:
    n = 0
    while x:
        x &= x - 1
        n += 1
    return n


@njit(cache=True, inline="always")
def move_order_score(stones, mask, move) -> int:
    """How many threats we own after ``move`` (Pons' move ordering heuristic)."""
    return count_bits(winning_cells(stones | move, mask))


@njit(cache=True, inline="always")
def mirrored_key(key):
    """The key of the position reflected left to right (columns are 7-bit fields of a key)."""
    out = 0
    for col in range(WIDTH):
        out |= ((key >> (col * COLUMN_BITS)) & FIELD_MASK) << ((WIDTH - 1 - col) * COLUMN_BITS)
    return out


@njit(cache=True, inline="always")
def position_key(stones, mask):
    """One number per position and its mirror: stones + mask marks each column's height with
    its lowest empty bit (Pons' key), and the smaller of it and the mirror's key is taken."""
    key = stones + mask
    return min(key, mirrored_key(key))


# ---- transposition table -------------------------------------------------------------------
@njit(cache=True, inline="always")
def table_slot(table, key):
    """(slot, check) of a position key in a table of ``2**bits`` slots."""
    hashed = (key * HASH_MULTIPLIER) & KEY_MASK
    hashed ^= hashed >> HASH_FOLD  # let the high key bits reach the slot bits
    return hashed & (table.shape[0] - 1), hashed >> MIN_TABLE_BITS


@njit(cache=True, inline="always")
def table_get(table, key) -> int:
    """The stored bound of ``key``, 0 if none."""
    slot, check = table_slot(table, key)
    entry = table[slot]
    if entry >> BOUND_BITS == check:
        return int(entry & ((1 << BOUND_BITS) - 1))
    return 0


@njit(cache=True, inline="always")
def table_put(table, key, bound) -> None:
    """Store a bound for ``key``, replacing whatever held the slot."""
    slot, check = table_slot(table, key)
    table[slot] = (check << BOUND_BITS) | bound


# ---- search ----------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def out_of_budget(counters) -> bool:
    return counters[NODES] > counters[BUDGET]


@njit(cache=True)
def negamax(stones, mask, moves, alpha, beta, search) -> int:
    """Pons' negamax contract: the exact score if it lies in ``[alpha, beta]``, else a bound
    on the far side of the window (``<= alpha`` or ``>= beta``).

    ``stones`` are the side to move's, which cannot win at once (callers check). When the node
    budget runs out the return value means nothing and nothing more is stored.
    """
    search.counters[NODES] += 1
    if out_of_budget(search.counters):
        return 0
    possible = non_losing_moves(stones, mask)
    if possible == 0:  # every move lets the opponent win with its next stone
        return -((CELLS - moves) // 2)
    if moves >= CELLS - 2:  # neither side can make four with the last two stones
        return 0

    # Nobody wins with the next two stones, which bounds the score from both sides.
    low = -((CELLS - 2 - moves) // 2)
    high = (CELLS - 1 - moves) // 2
    key = position_key(stones, mask)
    stored = table_get(search.table, key)
    if stored > BOUND_SPAN:
        low = max(low, stored - BOUND_SPAN + MIN_SCORE - 1)
    elif stored > 0:
        high = min(high, stored + MIN_SCORE - 1)
    if alpha < low:
        alpha = low
        if alpha >= beta:
            return alpha
    if beta > high:
        beta = high
        if alpha >= beta:
            return beta

    # Insertion sort by threats created; the best is taken from the end.
    ordered = search.ordered_moves[moves]
    ordered_scores = search.ordered_scores[moves]
    count = 0
    for col in INSERTION_ORDER:
        move = possible & (COLUMN_MASK << (col * COLUMN_BITS))
        if move:
            score = move_order_score(stones, mask, move)
            pos = count
            while pos > 0 and ordered_scores[pos - 1] > score:
                ordered[pos] = ordered[pos - 1]
                ordered_scores[pos] = ordered_scores[pos - 1]
                pos -= 1
            ordered[pos] = move
            ordered_scores[pos] = score
            count += 1

    for i in range(count - 1, -1, -1):
        move = ordered[i]
        # After the move the opponent is to move: its stones are the ones we do not own.
        score = -negamax(stones ^ mask, mask | move, moves + 1, -beta, -alpha, search)
        if out_of_budget(search.counters):
            return 0
        if score >= beta:
            table_put(search.table, key, score - MIN_SCORE + 1 + BOUND_SPAN)
            return score
        alpha = max(alpha, score)
    table_put(search.table, key, alpha - MIN_SCORE + 1)
    return alpha


@njit(cache=True, inline="always")
def half_toward_zero(x) -> int:
    """C's ``x / 2``: Pons' probe choice truncates toward zero."""
    return -((-x) // 2) if x < 0 else x // 2


@njit(cache=True)
def narrow_window(stones, mask, moves, window, search) -> bool:
    """Narrow ``window = [lo, hi]`` (known bounds of the score) with null-window probes until
    ``lo >= hi``; ``lo`` is then the score. Returns False when the node budget ran out first
    (the window holds what was proved so far, so a later call goes on from there).

    Probes go toward 0 first (halfway to the nearer bound on each side), as in Pons' solver:
    scores near 0 are common and probes close to them are cheap. ``hi`` may start below the
    true maximum (the weak search uses [-1, 1]); ``lo`` then ends above ``hi`` on a win.
    """
    if can_win_next(stones, mask):
        window[0] = window[1] = (CELLS + 1 - moves) // 2
        return True
    lo, hi = window[0], window[1]
    while lo < hi:
        probe = lo + (hi - lo) // 2
        if probe <= 0 and half_toward_zero(lo) < probe:
            probe = half_toward_zero(lo)
        elif probe >= 0 and half_toward_zero(hi) > probe:
            probe = half_toward_zero(hi)
        result = negamax(stones, mask, moves, probe, probe + 1, search)
        if out_of_budget(search.counters):
            break
        if result <= probe:
            hi = result
        else:
            lo = result
    window[0], window[1] = lo, hi
    return lo >= hi


@njit(cache=True)
def start_window(window, moves, weak) -> None:
    """The score window before any search: what the number of stones left allows, or the
    weak search's [-1, 1]."""
    if weak:
        window[0], window[1] = -1, 1
    else:
        window[0], window[1] = -((CELLS - moves) // 2), (CELLS + 1 - moves) // 2


@njit(cache=True, inline="always")
def column_move(mask, col):
    """The cell a stone dropped in ``col`` takes (0 if the column is full)."""
    return (mask + (1 << (col * COLUMN_BITS))) & (COLUMN_MASK << (col * COLUMN_BITS))


@njit(cache=True)
def start_child_windows(stones, mask, moves, weak, windows) -> None:
    """``windows[col]``: the start window of the position after playing ``col``, from the
    opponent's view; closed at once where the move wins (minus the win's score) or the column
    is full ([0, 0])."""
    wins = winning_cells(stones, mask) & playable_cells(mask)
    for col in range(WIDTH):
        move = column_move(mask, col)
        if move == 0:
            windows[col, 0] = windows[col, 1] = 0
        elif move & wins:
            windows[col, 0] = windows[col, 1] = -1 if weak else -((CELLS + 1 - moves) // 2)
        else:
            start_window(windows[col], moves + 1, weak)


@njit(cache=True)
def narrow_child_windows(stones, mask, moves, windows, search) -> bool:
    """``narrow_window`` for the position after each move: ``windows[col]`` is that
    position's window (the opponent's view); full columns start closed at [0, 0]. Returns
    False when the budget ran out (call again to go on)."""
    for col in range(WIDTH):
        window = windows[col]
        if window[0] < window[1]:
            move = column_move(mask, col)
            if not narrow_window(stones ^ mask, mask | move, moves + 1, window, search):
                return False
    return True


# ---- Python interface ------------------------------------------------------------------------
class Connect4Solver:
    """Exact (or win/draw/loss) scores of Connect Four positions, in Pons' convention.

    ``state`` is a ``zeroplay.games.connect4`` state array; positions must not be finished
    (``ValueError``). The transposition table lives as long as the solver, so positions
    solved one after another share work; ``reset()`` empties it.

    ``weak=True`` searches only the window [-1, 1]: the result is the outcome's sign
    (1 win, 0 draw, -1 loss). Measured on Pons' sets it takes about half the time on
    middle-game positions, but longer on positions with a quick win (Begin-Easy: 5 ms
    against 0.9 ms), where the exact search's probes near the high score prune harder.

    Time limits: numba cannot read the clock, so ``solve`` and ``limited_score`` run the
    compiled search in chunks of about ``CHUNK_SECONDS`` worth of nodes (at the node rate last
    measured) and read ``time.perf_counter()`` in between; a stopped search keeps its window
    and its proved bounds, so the next chunk goes on where it stopped.
    """

    #: Nodes per second assumed before the first chunk of a timed search has been measured.
    INITIAL_NODE_RATE = 5e6
    #: A timed search checks the clock after chunks of about this many seconds.
    CHUNK_SECONDS = 0.02

    def __init__(self, table_bits: int = 24):
        """``table_bits``: the table has ``2**table_bits`` slots of 4 bytes (24: 64 MiB)."""
        self._search_arrays = make_search(table_bits)
        self.nodes = 0  # nodes searched by the last call
        self._node_rate = self.INITIAL_NODE_RATE
        # Touch every page now (tens of ms for 64 MiB): left to the first searches, the page
        # faults cost them up to 0.1 s, which a time limit would have to absorb.
        self.reset()

    def reset(self) -> None:
        """Forget every stored bound."""
        self._search_arrays.table.fill(0)

    # ---- exact answers, however long they take ----
    def score(self, state: np.ndarray, weak: bool = False) -> int:
        """The score of ``state`` for the side to move."""
        score, _ = self.limited_score(state, weak=weak)
        assert score is not None
        return score

    def move_scores(self, state: np.ndarray, weak: bool = False) -> np.ndarray:
        """``int8[7]``: the score, for the side to move, of playing each column (an immediate
        win's, or minus the score of the position it leads to); ``FULL_COLUMN`` (-128, below
        any score, so ``argmax`` picks a legal move) where the column is full."""
        scores, _ = self.solve(state, seconds=None, weak=weak)
        assert scores is not None
        return scores

    # ---- answers within a limit ----
    def limited_score(
        self,
        state: np.ndarray,
        max_nodes: int | None = None,
        seconds: float | None = None,
        weak: bool = False,
    ) -> tuple[int | None, bool]:
        """``(score, True)`` if proved within ``max_nodes`` nodes and ``seconds`` (None: no
        limit), else ``(None, False)``."""
        stones, mask, moves = _unpack(state)
        window = np.empty(2, dtype=np.int64)
        start_window(window, moves, weak)
        search = self._search_arrays
        done = self._in_chunks(
            lambda: narrow_window(stones, mask, moves, window, search), max_nodes, seconds
        )
        if not done:
            return None, False
        return (int(np.sign(window[0])) if weak else int(window[0])), True

    def solve(
        self,
        state: np.ndarray,
        seconds: float | None = 1.0,
        weak: bool = False,
        max_nodes: int | None = None,
    ) -> tuple[np.ndarray | None, bool]:
        """``(move_scores, True)`` if every legal move is solved within ``seconds`` and
        ``max_nodes`` (None: no limit), else ``(None, False)``. Scores as in ``move_scores``."""
        stones, mask, moves = _unpack(state)
        windows = np.empty((WIDTH, 2), dtype=np.int64)
        start_child_windows(stones, mask, moves, weak, windows)
        search = self._search_arrays
        done = self._in_chunks(
            lambda: narrow_child_windows(stones, mask, moves, windows, search), max_nodes, seconds
        )
        if not done:
            return None, False
        child_scores = np.sign(windows[:, 0]) if weak else windows[:, 0]
        full = (mask >> TOP_CELLS) & 1 == 1
        return np.where(full, FULL_COLUMN, -child_scores).astype(np.int8), True

    def _in_chunks(
        self, search_step: Callable[[], bool], max_nodes: int | None, seconds: float | None
    ) -> bool:
        """Run ``search_step`` (a compiled search that stops when the node budget runs out and
        resumes where it stopped when called again) until it finishes (True) or a limit comes
        first (False). With a time limit the budget is cut in chunks of about
        ``CHUNK_SECONDS`` at the last measured node rate, and the clock is read in between."""
        counters = self._search_arrays.counters
        deadline = None if seconds is None else time.perf_counter() + seconds
        nodes_left = UNLIMITED if max_nodes is None else max_nodes
        self.nodes = 0
        while True:
            chunk = nodes_left
            if deadline is not None:
                chunk_seconds = min(deadline - time.perf_counter(), self.CHUNK_SECONDS)
                chunk = min(chunk, max(MIN_CHUNK_NODES, int(self._node_rate * chunk_seconds)))
            counters[NODES] = 0
            counters[BUDGET] = chunk
            started = time.perf_counter()
            done = search_step()
            elapsed = time.perf_counter() - started
            used = min(int(counters[NODES]), chunk)
            self.nodes += used
            nodes_left -= used
            if used >= MIN_CHUNK_NODES and elapsed > 0:
                self._node_rate = used / elapsed
            if done:
                return True
            if nodes_left <= 0 or (deadline is not None and time.perf_counter() >= deadline):
                return False


def _unpack(state: np.ndarray) -> tuple[int, int, int]:
    if state[STATUS] != ONGOING:
        raise ValueError("the game is over: there is nothing to solve")
    return int(state[STONES]), int(state[OCCUPIED]), int(state[PLY])


def label_row(moves: str, scores: np.ndarray) -> tuple[str, int, bool]:
    """A position's row in the label files' TSV (``moves score scores best_outcome``, as
    Pons' labels have it) from its ``move_scores``; its score; whether a mistake is possible
    (some legal move loses the best outcome)."""
    legal = scores != FULL_COLUMN
    best = int(scores[legal].max())
    sign = np.sign(scores.astype(np.int64))
    keeps = legal & (sign == np.sign(best))
    text = ",".join(str(int(s)) if ok else "x" for s, ok in zip(scores, legal, strict=True))
    best_outcome = "".join(str(a + 1) for a in np.flatnonzero(keeps))
    return f"{moves}\t{best}\t{text}\t{best_outcome}", best, bool((legal & ~keeps).any())


class PerfectConnect4:
    """Connect Four's perfect player (``zeroplay.games.base.PerfectPlayer``): the solver,
    given ``seconds`` a position; Pons' scores."""

    exhaustive = False  # the opening can take the solver minutes: agents need a fallback

    def __init__(self) -> None:
        self._solver: Connect4Solver | None = None  # its 64 MiB table made on first use

    @property
    def solver(self) -> Connect4Solver:
        if self._solver is None:
            self._solver = Connect4Solver()
        return self._solver

    def move_scores(self, state: np.ndarray, seconds: float) -> np.ndarray | None:
        scores, exact = self.solver.solve(state, seconds=seconds)
        return scores.astype(np.int64) if exact else None

    def describe_score(self, state: np.ndarray, score: int) -> str:
        """A win or loss and how soon: the winner completes four with its
        ``(22 - |score|)``th stone."""
        if score == 0:
            return "a draw"
        ply = int(state[2])
        if score > 0:
            moves = 22 - score - ply // 2
            return f"a win in {moves} move{'s' if moves != 1 else ''}"
        moves = 22 + score - (ply + 1) // 2
        return f"a loss in {moves} of the opponent's move{'s' if moves != 1 else ''}"
