"""The rows that learning reads: positions as the network sees them, one row each, with what
was learnt from them. ``Positions`` holds what every kind shares (input planes, legal masks,
plies) and the row operations (length, selection, concatenation); ``Samples`` adds
AlphaZero's targets (``zeroplay.learn.selfplay`` makes them, ``zeroplay.learn.replay`` keeps
them), ``Trajectories`` the steps of a policy-gradient learner (``zeroplay.pg.rollouts``).

Every field is an array with one row per position, so a kind is its fields and nothing
else; fields are named at construction (keywords only), since each kind adds its own."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Self

import numpy as np

from zeroplay.games import STATE_SIZE, Game


@dataclass(kw_only=True)
class Positions:
    """Rows of positions: what every kind of training data shares."""

    planes: np.ndarray  # (n, planes, rows, cols) float32: the network's input
    legal: np.ndarray  # (n, actions) bool
    ply: np.ndarray  # (n,) int16: moves played before the position

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The arrays of a row, in declaration order (the shared ones first)."""
        return tuple(f.name for f in fields(cls))

    def __len__(self) -> int:
        return len(self.planes)

    def select(self, rows: np.ndarray) -> Self:
        """The rows ``rows`` picks (indices or a boolean mask), as the same kind."""
        return type(self)(**{name: getattr(self, name)[rows] for name in self.field_names()})

    @classmethod
    def concat(cls, parts: list[Self]) -> Self:
        """``parts``' rows one after the other (at least one part)."""
        return cls(**{name: np.concatenate([getattr(p, name) for p in parts])
                      for name in cls.field_names()})

    @staticmethod
    def no_positions(game: Game) -> dict[str, np.ndarray]:
        """The shared fields of no rows, shaped for ``game``."""
        return {"planes": np.zeros((0, game.num_planes, *game.board_shape), dtype=np.float32),
                "legal": np.zeros((0, game.num_actions), dtype=np.bool_),
                "ply": np.zeros(0, dtype=np.int16)}


@dataclass(kw_only=True)
class Samples(Positions):
    """AlphaZero's training targets: search policies, value targets (the outcome), the root
    search's value (training can mix it into the value target), the game each sample
    came from and its state (where a later game can start: ``zeroplay.learn.restarts``),
    and the ply its game ended at (the moves-left head's target)."""

    policy: np.ndarray  # (n, actions) float32
    value: np.ndarray  # (n,) float32: final result from that position's side to move
    search_value: np.ndarray  # (n,) float32: root value (the proven one where solved)
    game: np.ndarray  # (n,) int32: the game it came from (its index in its iteration)
    # (n, STATE_SIZE) int64: the game state; a ply of -1 where none was recorded (older files)
    state: np.ndarray
    # (n,) int16: the ply the game ended at; -1 where it did not end on the board (a
    # resignation) or none was recorded (older files)
    end_ply: np.ndarray

    @property
    def moves_left(self) -> np.ndarray:
        """The plies from each position to its game's end (float32; negative where unknown)."""
        return np.where(self.end_ply >= 0, self.end_ply - self.ply, -1).astype(np.float32)

    @classmethod
    def empty(cls, game: Game) -> Samples:
        return cls(**cls.no_positions(game),
                   policy=np.zeros((0, game.num_actions), dtype=np.float32),
                   value=np.zeros(0, dtype=np.float32),
                   search_value=np.zeros(0, dtype=np.float32),
                   game=np.zeros(0, dtype=np.int32),
                   state=np.zeros((0, STATE_SIZE), dtype=np.int64),
                   end_ply=np.zeros(0, dtype=np.int16))


@dataclass(kw_only=True)
class Trajectories(Positions):
    """A policy-gradient learner's steps, game after game, each game's steps in order."""

    actions: np.ndarray  # (n,) int64
    log_probs: np.ndarray  # (n, actions) float32: the sampling policy, masked
    values: np.ndarray  # (n,) float32: the value head when the move was sampled
    rewards: np.ndarray  # (n,) float32
    dones: np.ndarray  # (n,) bool: the learner's last step of its game

    @property
    def taken_log_probs(self) -> np.ndarray:
        return self.log_probs[np.arange(len(self)), self.actions]
