"""The search settings (``SearchConfig``), passed to compiled code as a NamedTuple of scalars
(``SearchParams``), and the tree searches there are (``SEARCH_MODES``)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

from zeroplay.util.choices import SEARCH_MODES


class SearchParams(NamedTuple):
    """The compiled search's view of ``SearchConfig`` (numba takes NamedTuples, cached)."""

    c_puct: float
    fpu_value: float
    fpu_relative: bool
    dirichlet_alpha: float
    dirichlet_epsilon: float
    virtual_loss: float
    # Gumbel root search (``zeroplay.search.action_selection``); PUCT ignores these.
    max_considered_actions: int
    c_visit: float
    c_scale: float
    rescale_values: bool
    gumbel_scale: float
    # KataGo's forced playouts and policy-target pruning (PUCT, noised roots only).
    forced_playouts: float


@dataclass(frozen=True)
class SearchConfig:
    """Search settings (PUCT, and Gumbel root search with ``search="gumbel"``).

    ``fpu_value`` is the Q given to an unvisited child: the parent's Q plus ``fpu_value`` when
    ``fpu_relative`` (e.g. -0.25, a reduction), else ``fpu_value`` itself (e.g. 1.0: try every
    move once before trusting values, as rollout UCT does). ``dirichlet_alpha`` None means
    10 / (typical number of legal moves), the scaling AlphaZero's 0.3 for chess implies.
    """

    simulations: int = 200
    c_puct: float = 1.5
    fpu_value: float = -0.25
    fpu_relative: bool = True
    dirichlet_alpha: float | None = None
    dirichlet_epsilon: float = 0.0  # 0: no root noise (play); self-play sets 0.25
    virtual_loss: float = 1.0
    # >1 gathers several leaves a tree per batch (virtual loss); Gumbel takes one a tree
    leaves_per_tree: int = 1
    # Gather at least this many leaves per evaluator call, raising leaves_per_tree when few
    # trees are searched (a single game against a network).
    min_batch_leaves: int = 1
    reuse_tree: bool = True
    # "puct" (AlphaZero's) or "gumbel" (Gumbel root search with sequential halving,
    # Danihelka et al. 2022): m = max_considered_actions root moves are sampled without
    # replacement, and sigma(q) = (c_visit + max visits) * c_scale * q scales values.
    search: str = "puct"
    max_considered_actions: int = 16
    c_visit: float = 50.0
    c_scale: float = 0.1
    # Min-max rescale each node's completed Q to [0, 1] before sigma (mctx's default,
    # rescale_values=True); off: raw values in [-1, 1], as the paper's formula reads.
    rescale_values: bool = False
    # Scale of the Gumbel draw at the root: 1 samples the candidates and the move (self-play
    # explores with it); 0 considers the top moves by prior and plays the best (mctx's
    # advice for evaluation in perfect-information games).
    gumbel_scale: float = 0.0
    # KataGo's forced playouts (Wu 2019, section 3.1), k: at a root with Dirichlet noise,
    # every move with fewer than sqrt(k * prior * root visits) visits is visited next, and
    # the policy target then prunes the visits that only forcing or exploration gave (the
    # ``SearchOutput``'s policy; its visits stay as searched). 0: off (KataGo uses 2).
    forced_playouts: float = 0.0

    def __post_init__(self) -> None:
        if self.search not in SEARCH_MODES:
            raise ValueError(f"search {self.search!r}: expected one of {', '.join(SEARCH_MODES)}")
        if self.max_considered_actions < 1:
            raise ValueError(f"max_considered_actions {self.max_considered_actions}: expected >= 1")
        if self.forced_playouts < 0:
            raise ValueError(f"forced_playouts {self.forced_playouts}: expected >= 0")

    def params(self, typical_legal_moves: float) -> SearchParams:
        alpha = self.dirichlet_alpha
        if alpha is None:
            alpha = 10.0 / typical_legal_moves
        return SearchParams(
            float(self.c_puct),
            float(self.fpu_value),
            bool(self.fpu_relative),
            float(alpha),
            float(self.dirichlet_epsilon),
            float(self.virtual_loss),
            int(self.max_considered_actions),
            float(self.c_visit),
            float(self.c_scale),
            bool(self.rescale_values),
            float(self.gumbel_scale),
            float(self.forced_playouts),
        )

    def with_(self, **changes) -> SearchConfig:
        return replace(self, **changes)


# Rollout values are noisy and unbiased: explore more, and try every move before judging it.
ROLLOUT_SEARCH = SearchConfig(simulations=1000, c_puct=3.0, fpu_value=1.0, fpu_relative=False)
