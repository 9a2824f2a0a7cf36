"""Othello's rules in plain Python, sharing no code with ``zeroplay.games.othello6``: the
game's ``Reference.rules`` for the conformance kit, and the rule tests' oracle.

A board is a list of rows of ``0`` (empty), ``1`` (Black) or ``2`` (White), row 0 at the top;
flips are found by walking the 8 directions one cell at a time. Actions are the game's:
``row * size + col`` for a placement, ``size * size`` for a pass.
"""

from __future__ import annotations

from dataclasses import dataclass

STEPS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]


def start(size: int) -> list[list[int]]:
    """White on the centre's main diagonal, Black on the other."""
    board = [[0] * size for _ in range(size)]
    m = size // 2
    board[m - 1][m - 1] = board[m][m] = 2
    board[m - 1][m] = board[m][m - 1] = 1
    return board


def flips(board: list[list[int]], player: int, row: int, col: int) -> list[tuple[int, int]]:
    """The cells ``player`` turns over by playing at (row, col); [] when it may not."""
    size = len(board)
    if board[row][col]:
        return []
    found = []
    for dr, dc in STEPS:
        line, r, c = [], row + dr, col + dc
        while 0 <= r < size and 0 <= c < size and board[r][c] == 3 - player:
            line.append((r, c))
            r, c = r + dr, c + dc
        if line and 0 <= r < size and 0 <= c < size and board[r][c] == player:
            found += line
    return found


def moves(board: list[list[int]], player: int) -> list[int]:
    size = len(board)
    return [r * size + c for r in range(size) for c in range(size) if flips(board, player, r, c)]


def play(board: list[list[int]], player: int, cell: int) -> list[list[int]]:
    size = len(board)
    row, col = divmod(cell, size)
    child = [list(line) for line in board]
    for r, c in flips(board, player, row, col):
        child[r][c] = player
    child[row][col] = player
    return child


def perft(board: list[list[int]], player: int, depth: int) -> int:
    """Positions after exactly ``depth`` plies (a pass is a ply; a finished game counts
    nothing)."""
    if depth == 0:
        return 1
    found = moves(board, player)
    if not found:
        if not moves(board, 3 - player):
            return 0
        return perft(board, 3 - player, depth - 1)
    return sum(perft(play(board, player, m), 3 - player, depth - 1) for m in found)


@dataclass(frozen=True)
class Position:
    board: list[list[int]]
    player: int = 1  # the side to move


class PlainOthello:
    """``zeroplay.games.base.ReferenceRules`` for Othello on a ``size`` board."""

    def __init__(self, size: int = 6):
        self.size = size

    def initial(self) -> Position:
        return Position(start(self.size))

    def winner(self, position: Position) -> int | None:
        board, player = position.board, position.player
        if moves(board, player) or moves(board, 3 - player):
            return None
        black = sum(row.count(1) for row in board)
        white = sum(row.count(2) for row in board)
        return 0 if black == white else (1 if black > white else 2)

    def legal(self, position: Position) -> list[int]:
        if self.winner(position) is not None:
            return []
        return moves(position.board, position.player) or [self.size * self.size]

    def play(self, position: Position, action: int) -> Position:
        assert action in self.legal(position), action
        if action == self.size * self.size:
            return Position(position.board, 3 - position.player)
        return Position(play(position.board, position.player, action), 3 - position.player)

    def board(self, position: Position) -> list[int]:
        return [cell for row in position.board for cell in row]
