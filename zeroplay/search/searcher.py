"""The Python face of the search: B game slots, each with its own tree, searched together."""

from __future__ import annotations

import os
import sys
import time
from typing import NamedTuple

import numpy as np

from zeroplay.games import STATE_SIZE, Game
from zeroplay.search import gumbel, tree
from zeroplay.search import puct as search
from zeroplay.search.config import SearchConfig
from zeroplay.search.evaluators import Evaluator
from zeroplay.search.rng import make_seeds
from zeroplay.util.errors import UserError


class StepOutput(NamedTuple):
    """One search step's outcome for a batch of slots (row ``i`` is ``slots[i]``)."""

    visits: np.ndarray  # (n, actions) int32: root visit counts
    values: np.ndarray  # (n,) float64: root value for the side to move, exact where proven
    proven: np.ndarray  # (n,) bool: the root's result is proven
    actions: np.ndarray  # (n,) int64: the move chosen at each slot's temperature


class SearchTooLargeError(UserError):
    """A simulation count (or number of games) whose trees would not fit in memory."""


def available_memory_bytes() -> int:
    """Memory the system can give without swapping (MemAvailable), or physical memory."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


# Trees may take this share of the available memory; the rest is the network's and the OS's.
TREE_MEMORY_SHARE = 0.5


def check_tree_fits(num_trees: int, simulations: int, num_actions: int, reuse: bool) -> None:
    """Refuse, in one line, trees that would not fit in memory (rather than failing with an
    allocation error, or being killed by the kernel later on a machine that overcommits)."""
    per_tree = tree.node_bytes() * num_trees

    def need(sims: int) -> int:
        return tree.capacity_for(sims, num_actions, reuse) * per_tree

    budget = TREE_MEMORY_SHARE * available_memory_bytes()
    if need(simulations) <= budget:
        return
    largest = int(simulations * budget / need(simulations))  # capacity grows linearly
    while largest > 0 and need(largest) > budget:
        largest -= 1
    games = f" for each of {num_trees:,} games" if num_trees > 1 else ""
    raise SearchTooLargeError(
        f"{simulations:,} simulations a move{games} need {need(simulations) / 2**30:,.1f} GiB "
        f"of search tree, more than the {budget / 2**30:,.1f} GiB this machine can spare; "
        f"at most {largest:,} fit")


_announced = False


def has_cached_code(kernels: tuple) -> bool | None:
    """Whether numba's cache holds current compiled code for every one of ``kernels`` (an
    index stamped with today's sources), so a new process loads rather than compiles them;
    None when numba's cache layout is not the one known here."""
    try:
        return all(bool(kernel._cache._cache_file._load_index()) for kernel in kernels)
    except (AttributeError, OSError, EOFError, ValueError):
        return None


def announce_first_compile(kernels: tuple) -> None:
    """On a terminal, say once that the search engine is being compiled when ``kernels``
    (the entry points the search will call) are not in the cache: the first search of a
    fresh install takes tens of seconds with nothing else to show for it."""
    global _announced
    if _announced or not sys.stderr.isatty():
        return
    _announced = True
    if has_cached_code(kernels) is False:  # unknown layout: say nothing rather than guess
        print("compiling the search engine (once: later runs load it from the cache)...",
              file=sys.stderr, flush=True)


class Searcher:
    """Runs batched searches over ``num_trees`` game slots with one evaluator: PUCT, or
    Gumbel root search when ``config.search == "gumbel"`` (``zeroplay.search.gumbel``).

    The interpreter does a constant amount of work per batch of leaves: all tree walking,
    expansion and backup happens in compiled code (``zeroplay.search.puct``).
    """

    def __init__(
        self,
        game: Game,
        evaluator: Evaluator,
        config: SearchConfig,
        num_trees: int = 1,
        seed: int = 0,
    ):
        self.game = game
        self.evaluator = evaluator
        self.config = config
        self.params = config.params(game.typical_legal_moves)
        capacity = tree.capacity_for(config.simulations, game.num_actions, config.reuse_tree)
        check_tree_fits(num_trees, config.simulations, game.num_actions, config.reuse_tree)
        announce_first_compile(self.entry_kernels())
        self.tree = tree.make_tree(num_trees, capacity, make_seeds(seed, num_trees))
        batch = num_trees * max(1, config.leaves_per_tree) + max(1, config.min_batch_leaves)
        self.leaves = search.make_leaf_buffer(
            batch, game.num_actions, (game.num_planes, *game.board_shape)
        )
        self._visits = np.zeros(game.num_actions, dtype=np.int32)
        self.gumbel = None
        if config.search == "gumbel":
            self.gumbel = gumbel.make_gumbel_state(num_trees, game.num_actions,
                                                   config.simulations)
        self.num_trees = num_trees
        self.seconds = 0.0  # wall time inside search(), evaluator calls included
        self.evaluator_calls = 0  # Python evaluator calls (batches of leaves) so far
        self.leaves_evaluated = 0  # leaves in those calls

    def entry_kernels(self) -> tuple:
        """The compiled entry points ``search`` calls with this evaluator and search mode
        (the rest are compiled with them): the notice checks that these are cached."""
        module = gumbel if self.config.search == "gumbel" else search
        if self.evaluator.compiled_kind is not None:
            return module.select_leaves, module.run_compiled  # run_compiled calls select_leaves
        return module.select_leaves, search.expand_and_backup

    # ---- roots ----------------------------------------------------------------------------
    def set_root(self, slot: int, state: np.ndarray) -> None:
        tree.reset_root(self.tree, slot, state)

    def advance(self, slot: int, action: int, next_state: np.ndarray) -> None:
        """The game in ``slot`` moved on by ``action`` to ``next_state``: keep the subtree."""
        if self.config.reuse_tree:
            tree.advance(self.tree, slot, action, next_state)
        else:
            tree.reset_root(self.tree, slot, next_state)

    # ---- searching ------------------------------------------------------------------------
    def search(
        self, slots: np.ndarray, simulations: int | np.ndarray | None = None,
        add_noise: bool | np.ndarray = False,
    ) -> None:
        """Run ``simulations`` (default: the config's; or one count per slot, in the order of
        ``slots``) more simulations in each slot's tree, all slots batched together, with
        Dirichlet noise at the roots ``add_noise`` says (all, none, or one flag a slot)."""
        start = time.perf_counter()
        try:
            self._search(np.asarray(slots, dtype=np.int64), simulations, add_noise)
        finally:
            self.seconds += time.perf_counter() - start

    def _search(self, slots: np.ndarray, simulations: int | np.ndarray | None,
                add_noise: bool | np.ndarray) -> None:
        counts = np.full(len(slots), self.config.simulations, dtype=np.int64)
        if simulations is not None:
            counts[:] = simulations
        if len(counts) and counts.max() > self.config.simulations:
            raise ValueError(f"{counts.max()} simulations: the trees are sized for at most "
                             f"{self.config.simulations}")
        targets = np.zeros(self.num_trees, dtype=np.int64)
        targets[slots] = counts
        target = int(counts.max()) if len(counts) else 0  # room to make in each kept tree
        noisy = np.zeros(self.num_trees, dtype=np.bool_)
        noisy[slots] = add_noise
        kind = self.evaluator.compiled_kind
        gid = self.game.game_id
        planes = bool(self.evaluator.needs_planes)
        gs = self.gumbel
        if gs is not None:
            # One leaf a tree per evaluator call: the halving schedule is sequential.
            gumbel.begin_search(self.tree, gs, slots, noisy, self.params, target,
                                self.game.num_actions)
            if kind is not None:
                gumbel.run_compiled(gid, kind, self.tree, gs, slots, targets, self.params,
                                    self.leaves)
                return

            def select() -> int:
                return gumbel.select_leaves(gid, self.tree, gs, slots, targets, self.params,
                                            self.leaves, planes)
        else:
            leaves_per_tree = max(1, self.config.leaves_per_tree,
                                  -(-self.config.min_batch_leaves // max(1, len(slots))))
            search.begin_search(self.tree, slots, noisy, self.params, target,
                                self.game.num_actions)
            if kind is not None:
                search.run_compiled(gid, kind, self.tree, slots, targets, leaves_per_tree,
                                    self.params, self.leaves)
                return

            def select() -> int:
                return search.select_leaves(gid, self.tree, slots, targets, leaves_per_tree,
                                            self.params, self.leaves, planes)
        while True:
            count = select()
            if count == 0:
                return
            self.evaluator_calls += 1
            self.leaves_evaluated += count
            priors, values = self.evaluator.evaluate(
                self.game,
                self.leaves.planes[:count],
                self.leaves.legal[:count],
                self.leaves.state[:count],
            )
            search.expand_and_backup(gid, self.tree, count, self.leaves,
                                     np.ascontiguousarray(priors, dtype=np.float32),
                                     np.ascontiguousarray(values, dtype=np.float32), self.params)

    def step(self, slots: np.ndarray, temperatures: np.ndarray) -> StepOutput:
        """Read the searched roots of ``slots`` in one compiled call (no per-slot calls)."""
        slots = np.asarray(slots, dtype=np.int64)
        n = len(slots)
        out = StepOutput(np.zeros((n, self.game.num_actions), dtype=np.int32),
                         np.zeros(n), np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.int64))
        search.root_outputs(self.tree, slots, np.asarray(temperatures, dtype=np.float64),
                            *out)
        if self.gumbel is not None:  # the move is the halving's survivor, not by visits
            out.actions[:] = [self.choose(int(slot)) for slot in slots]
        return out

    def advance_many(self, slots: np.ndarray,
                     actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Play ``actions[i]`` in slot ``slots[i]`` (every tree in one compiled call): the
        positions reached and whether each ended its game (those trees are left as they
        were, for ``set_root`` to reuse)."""
        slots = np.asarray(slots, dtype=np.int64)
        next_states = np.zeros((len(slots), STATE_SIZE), dtype=np.int64)
        finished = np.zeros(len(slots), dtype=np.bool_)
        tree.advance_many(self.game.game_id, self.tree, slots,
                          np.asarray(actions, dtype=np.int64), self.config.reuse_tree,
                          next_states, finished)
        return next_states, finished

    @property
    def failed_expansions(self) -> int:
        """Leaves that could not be expanded for want of room: 0 unless the trees were
        replaced by smaller ones (a test does that on purpose)."""
        return int(self.tree.failed_expansions.sum())

    # ---- results --------------------------------------------------------------------------
    def choose(self, slot: int, temperature: float = 0.0) -> int:
        """The move to play. Gumbel search ignores ``temperature``: its Gumbel draw already
        samples (the final choice is a sample from the improved policy, in the limit)."""
        if self.gumbel is not None:
            return int(gumbel.choose_action(self.tree, self.gumbel, slot, self.params))
        return int(search.choose_action(self.tree, slot, temperature))

    def improved_policy(self, slot: int) -> np.ndarray:
        """``softmax(logits + sigma(completed Q))`` over the root's moves (Gumbel search's
        policy target; defined for a PUCT tree too), indexed by action."""
        out = np.zeros(self.game.num_actions, dtype=np.float64)
        gumbel.improved_policy(self.tree, slot, self.params, out)
        return out

    def proven_policy(self, slot: int) -> np.ndarray | None:
        """Where the search proved the root a win or a draw: the visit distribution over the
        moves proven to keep that result (uniform over them where none was visited), by
        action; None where the root is unproven or lost (every move then loses alike)."""
        t = self.tree
        if not t.solved[slot, 0] or -t.solved_value[slot, 0] < 0:
            return None
        result = -t.solved_value[slot, 0]  # for the side to move at the root
        start = t.first_child[slot, 0]
        children = range(start, start + t.num_children[slot, 0])
        best = [c for c in children if t.solved[slot, c] and t.solved_value[slot, c] == result]
        out = np.zeros(self.game.num_actions, dtype=np.float64)
        for child in best:
            out[t.action[slot, child]] = t.visits[slot, child]
        if out.sum() == 0:
            out[[t.action[slot, c] for c in best]] = 1.0
        return out / out.sum()

    def visit_counts(self, slot: int) -> np.ndarray:
        visits = np.zeros(self.game.num_actions, dtype=np.int64)
        search.root_visits(self.tree, slot, self._visits)
        visits[:] = self._visits
        return visits

    def value(self, slot: int) -> float:
        return float(search.root_value(self.tree, slot))

    def move_values(self, slot: int) -> np.ndarray:
        """Each root move's value for the side to move at the root, by action: exact where
        the move is proven, else its search average; NaN for moves not visited."""
        t = self.tree
        values = np.full(self.game.num_actions, np.nan)
        start = t.first_child[slot, 0]
        if start < 0:  # the root was never expanded
            return values
        for child in range(start, start + t.num_children[slot, 0]):
            if t.solved[slot, child]:  # stored for the side that moved into the child
                values[t.action[slot, child]] = float(t.solved_value[slot, child])
            elif t.visits[slot, child] > 0:
                values[t.action[slot, child]] = t.value_sum[slot, child] / t.visits[slot, child]
        return values

    def root_solved(self, slot: int) -> int | None:
        """The proven result for the side to move at the root (1, 0, -1), or None."""
        if not self.tree.solved[slot, 0]:
            return None
        return -int(self.tree.solved_value[slot, 0])


WARM_UP_SIMULATIONS = 16  # enough to reach every kernel a search calls


def warm_up(game: Game, evaluator: Evaluator, config: SearchConfig) -> None:
    """A tiny search of ``game``'s opening through every compiled kernel that a search with
    ``evaluator`` and ``config`` calls, so that numba compiles them (or loads them from its
    cache) now: ``zeroplay play`` runs it in a background thread while the board is drawn
    and the player thinks. Pass a copy of the evaluator: its random numbers and counters
    move on."""
    searcher = Searcher(game, evaluator,
                        config.with_(simulations=min(config.simulations, WARM_UP_SIMULATIONS)))
    state = game.initial_state()
    searcher.set_root(0, state)
    searcher.search(np.arange(1))
    searcher.visit_counts(0)
    searcher.value(0)
    searcher.root_solved(0)
    action = searcher.choose(0)
    if config.search == "gumbel":
        searcher.improved_policy(0)
    searcher.advance(0, action, game.apply(state, action))
