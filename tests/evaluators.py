"""Evaluators the tests share: exact values, called from Python."""

from __future__ import annotations

import numpy as np

from zeroplay.games import TICTACTOE
from zeroplay.play.perfect import Solver


class PerfectTicTacToe:
    """Uniform priors and the exact minimax value of each leaf (called from Python)."""

    compiled_kind = None
    needs_planes = False

    def __init__(self):
        self.solver = Solver(TICTACTOE)

    def evaluate(self, game, planes, legal, states):
        priors = (legal / legal.sum(axis=1, keepdims=True)).astype(np.float32)
        values = np.array([self.solver.value(s) for s in states], dtype=np.float32)
        return priors, values
