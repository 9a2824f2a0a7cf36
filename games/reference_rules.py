"""Independent plain-Python rules of tic-tac-toe and Connect Four, for checking ``games``:
the built-in games' ``Reference.rules`` (``PlainRules``), which the conformance kit plays side
by side with their compiled rules, and the tests' oracle.

Nothing here is shared with the games' own modules: boards are lists of lists of ``0``
(empty), ``1`` or ``2`` (player), and wins are found by walking every row, column and
diagonal of the board.
``board[0]`` is the TOP row for both games; a Connect Four stone dropped in a column lands on
the lowest empty row, i.e. the highest row index that is still empty.

Moves use the games' action numbering: tic-tac-toe cell ``row * 3 + col`` (row 0 on top),
Connect Four column ``0..6`` (left to right).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

HORIZONTAL, VERTICAL, DIAGONAL, ANTI_DIAGONAL = "horizontal", "vertical", "diagonal", "anti"
# (row step, column step) of every line direction; "diagonal" runs top-left to bottom-right,
# "anti" runs top-right to bottom-left (i.e. bottom-left to top-right).
DIRECTIONS = {
    HORIZONTAL: (0, 1),
    VERTICAL: (1, 0),
    DIAGONAL: (1, 1),
    ANTI_DIAGONAL: (1, -1),
}


@dataclass
class RefState:
    """A position: the board, whose turn it is, and the moves that led here."""

    rows: int
    cols: int
    connect: int
    gravity: bool
    board: list[list[int]]
    player: int = 1  # side to move
    moves: list[int] = field(default_factory=list)
    result: int | None = None  # winner(self), kept up to date by play()

    def copy(self) -> RefState:
        return RefState(
            self.rows,
            self.cols,
            self.connect,
            self.gravity,
            [list(r) for r in self.board],
            self.player,
            list(self.moves),
            self.result,
        )


def new_tictactoe() -> RefState:
    return RefState(3, 3, 3, False, [[0] * 3 for _ in range(3)])


def new_connect4() -> RefState:
    return RefState(6, 7, 4, True, [[0] * 7 for _ in range(6)])


def new_game(name: str) -> RefState:
    return {"tictactoe": new_tictactoe, "connect4": new_connect4}[name]()


# ---- outcome --------------------------------------------------------------------------------
@cache
def all_lines(rows: int, cols: int, connect: int) -> tuple[tuple[str, tuple], ...]:
    """Every line of ``connect`` cells on the board, as ``(direction, ((r, c), ...))``.

    Built by trying each starting cell in each direction and keeping the lines that stay on
    the board (tic-tac-toe: 3 rows, 3 columns, 2 diagonals; Connect Four: 69 lines).
    """
    lines = []
    for name, (dr, dc) in DIRECTIONS.items():
        for r in range(rows):
            for c in range(cols):
                cells = tuple((r + k * dr, c + k * dc) for k in range(connect))
                if all(0 <= rr < rows and 0 <= cc < cols for rr, cc in cells):
                    lines.append((name, cells))
    return tuple(lines)


def winning_lines(s: RefState) -> list[tuple[int, str]]:
    """Every ``(player, direction)`` that has ``connect`` stones in a line somewhere.

    A direction is listed once per player even when several lines of it are complete.
    """
    found: set[tuple[int, str]] = set()
    board = s.board
    for name, cells in all_lines(s.rows, s.cols, s.connect):
        r, c = cells[0]
        who = board[r][c]
        if who and all(board[rr][cc] == who for rr, cc in cells):
            found.add((who, name))
    return sorted(found)


def board_full(s: RefState) -> bool:
    return all(cell != 0 for row in s.board for cell in row)


def winner(s: RefState) -> int | None:
    """1 or 2 for a win, 0 for a full board without a win, None while the game goes on."""
    players = {who for who, _ in winning_lines(s)}
    if len(players) > 1:  # cannot happen in a legal game
        raise AssertionError(f"both players have a line: {s.board}")
    if players:
        return players.pop()
    if board_full(s):
        return 0
    return None


def is_over(s: RefState) -> bool:
    return s.result is not None


# ---- moves ----------------------------------------------------------------------------------
def landing_row(s: RefState, col: int) -> int | None:
    """The row a Connect Four stone dropped in ``col`` lands on, or None for a full column."""
    for r in range(s.rows - 1, -1, -1):
        if s.board[r][col] == 0:
            return r
    return None


def legal_moves(s: RefState) -> list[int]:
    """Moves the side to move may play (none once the game is over)."""
    if is_over(s):
        return []
    if s.gravity:
        return [c for c in range(s.cols) if s.board[0][c] == 0]
    return [r * s.cols + c for r in range(s.rows) for c in range(s.cols) if s.board[r][c] == 0]


def cell_of_move(s: RefState, move: int) -> tuple[int, int]:
    if s.gravity:
        r = landing_row(s, move)
        if r is None:
            raise ValueError(f"column {move} is full")
        return r, move
    return divmod(move, s.cols)


def play(s: RefState, move: int) -> RefState:
    """A new state with ``move`` played by the side to move."""
    if move not in legal_moves(s):
        raise ValueError(f"illegal move {move} in {s.board}")
    t = s.copy()
    r, c = cell_of_move(t, move)
    t.board[r][c] = t.player
    t.player = 3 - t.player
    t.moves.append(move)
    t.result = winner(t)
    return t


def play_moves(s: RefState, moves: list[int]) -> RefState:
    for m in moves:
        s = play(s, m)
    return s


def from_notation(name: str, text: str) -> RefState:
    """Play a sequence such as ``"4453"`` (1-based digits) from the empty board."""
    return play_moves(new_game(name), [int(ch) - 1 for ch in text])


def winning_moves(s: RefState) -> list[int]:
    """Legal moves that would win on the spot for the side to move."""
    return [m for m in legal_moves(s) if winner(play(s, m)) == s.player]


# ---- network input --------------------------------------------------------------------------
def encode(s: RefState) -> list[list[list[float]]]:
    """Three planes ``[own][row][col]``, ``[opponent]...``, ``[ones]``: the side to move's view.

    Plane row 0 is ``board[0]``, the top of the board.
    """
    me, other = s.player, 3 - s.player
    own = [[1.0 if s.board[r][c] == me else 0.0 for c in range(s.cols)] for r in range(s.rows)]
    opp = [[1.0 if s.board[r][c] == other else 0.0 for c in range(s.cols)] for r in range(s.rows)]
    ones = [[1.0] * s.cols for _ in range(s.rows)]
    return [own, opp, ones]


def board_key(s: RefState) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(row) for row in s.board)


class PlainRules:
    """These rules as a ``zeroplay.games.base.ReferenceRules`` for the game called ``name``."""

    def __init__(self, name: str):
        self.name = name

    def initial(self) -> RefState:
        return new_game(self.name)

    def legal(self, position: RefState) -> list[int]:
        return legal_moves(position)

    def play(self, position: RefState, action: int) -> RefState:
        return play(position, action)

    def winner(self, position: RefState) -> int | None:
        return position.result

    def board(self, position: RefState) -> list[int]:
        return [cell for row in position.board for cell in row]
