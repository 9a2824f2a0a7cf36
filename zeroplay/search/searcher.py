"""The Python face of the search: B game slots, each with its own tree, searched together."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from zeroplay.games import STATE_SIZE, Game
from zeroplay.search import loop, tree
from zeroplay.search.action_selection import GUMBEL, PUCT
from zeroplay.search.base import (
    SearchOutput,
    make_gumbel_state,
    make_leaf_buffer,
    make_search_output,
)
from zeroplay.search.config import SearchConfig
from zeroplay.search.evaluators import Evaluator
from zeroplay.search.rng import make_seeds
from zeroplay.util.errors import UserError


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
    Gumbel root search when ``config.search == "gumbel"``; both run the one compiled loop
    (``zeroplay.search.loop``) with their own rules (``zeroplay.search.action_selection``).

    One call a move: ``search`` runs the simulations and returns the ``SearchOutput`` of
    every searched root (move, policy target, values, proofs); ``advance_many`` then plays
    the moves (tree reuse). The interpreter does a constant amount of work per batch of
    leaves: all tree walking, expansion and backup happens in compiled code.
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
        self.rule = GUMBEL if config.search == "gumbel" else PUCT
        capacity = tree.capacity_for(config.simulations, game.num_actions, config.reuse_tree)
        check_tree_fits(num_trees, config.simulations, game.num_actions, config.reuse_tree)
        announce_first_compile(self.entry_kernels())
        self.tree = tree.make_tree(num_trees, capacity, make_seeds(seed, num_trees))
        batch = num_trees * max(1, config.leaves_per_tree) + max(1, config.min_batch_leaves)
        self.leaves = make_leaf_buffer(
            batch, game.num_actions, (game.num_planes, *game.board_shape)
        )
        # The Gumbel rule's per-tree draw; PUCT passes a one-column placeholder (the loop is
        # the same compiled code for both rules).
        if self.rule == GUMBEL:
            self.gumbel = make_gumbel_state(num_trees, game.num_actions, config.simulations)
        else:
            self.gumbel = make_gumbel_state(num_trees, 1, 0)
        self.num_trees = num_trees
        self.seconds = 0.0  # wall time inside search(), evaluator calls included
        self.evaluator_calls = 0  # Python evaluator calls (batches of leaves) so far
        self.leaves_evaluated = 0  # leaves in those calls

    def entry_kernels(self) -> tuple:
        """The compiled entry points a search calls with this evaluator (the rest are
        compiled with them), the same for both rules: the notice checks these are cached."""
        # run_compiled calls select_leaves, whose own cache entry is written with it
        after = loop.run_compiled if self.evaluator.compiled_kind is not None else (
            loop.expand_and_backup)
        return loop.begin_search, loop.select_leaves, after, loop.read_roots

    # ---- roots ----------------------------------------------------------------------------
    def set_root(self, slot: int, state: np.ndarray) -> None:
        tree.reset_root(self.tree, slot, state)

    def advance(self, slot: int, action: int, next_state: np.ndarray) -> None:
        """The game in ``slot`` moved on by ``action`` to ``next_state``: keep the subtree."""
        if self.config.reuse_tree:
            tree.advance(self.tree, slot, action, next_state)
        else:
            tree.reset_root(self.tree, slot, next_state)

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

    # ---- searching ------------------------------------------------------------------------
    def search(
        self, slots: np.ndarray, simulations: int | np.ndarray | None = None,
        add_noise: bool | np.ndarray = False, fresh: bool | np.ndarray = False,
        temperatures: float | np.ndarray = 0.0,
    ) -> SearchOutput:
        """Search ``slots`` and return their ``SearchOutput`` (row ``i`` is ``slots[i]``):
        ``simulate`` then ``read``, one call a move."""
        self.simulate(slots, simulations, add_noise, fresh)
        return self.read(slots, temperatures)

    def simulate(
        self, slots: np.ndarray, simulations: int | np.ndarray | None = None,
        add_noise: bool | np.ndarray = False, fresh: bool | np.ndarray = False,
    ) -> None:
        """Run ``simulations`` (default: the config's; or one count per slot, in the order of
        ``slots``) more simulations in each slot's tree, all slots batched together, with
        Dirichlet noise at the roots ``add_noise`` says and the kept subtree dropped where
        ``fresh`` says (each: all, none, or one flag a slot). A search in chunks calls this
        for each chunk and ``read`` once at the end."""
        start = time.perf_counter()
        try:
            self._simulate(np.asarray(slots, dtype=np.int64), simulations, add_noise, fresh)
        finally:
            self.seconds += time.perf_counter() - start

    def read(self, slots: np.ndarray, temperatures: float | np.ndarray = 0.0) -> SearchOutput:
        """The ``SearchOutput`` of the roots of ``slots`` as they stand, in one compiled
        call; the moves are chosen at ``temperatures`` (PUCT; one a slot, or one for all)."""
        slots = np.asarray(slots, dtype=np.int64)
        out = make_search_output(len(slots), self.game.num_actions)
        temps = np.zeros(len(slots), dtype=np.float64)
        temps[:] = temperatures
        loop.read_roots(self.rule, self.tree, self.gumbel, slots, temps, self.params, out)
        return out

    def _simulate(self, slots: np.ndarray, simulations: int | np.ndarray | None,
                  add_noise: bool | np.ndarray, fresh: bool | np.ndarray) -> None:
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
        restart = np.zeros(self.num_trees, dtype=np.bool_)
        restart[slots] = fresh
        kind = self.evaluator.compiled_kind
        gid, rule, params = self.game.game_id, self.rule, self.params
        # Gumbel takes one leaf a tree (the loop enforces it); PUCT at least
        # min_batch_leaves a batch, by virtual loss when few trees are searched.
        leaves_per_tree = max(1, self.config.leaves_per_tree,
                              -(-self.config.min_batch_leaves // max(1, len(slots))))
        loop.begin_search(self.tree, self.gumbel, slots, noisy, restart, params, target,
                          self.game.num_actions)
        if kind is not None:
            loop.run_compiled(gid, kind, rule, self.tree, self.gumbel, slots, targets,
                              leaves_per_tree, params, self.leaves)
            return
        planes = bool(self.evaluator.needs_planes)
        while True:
            count = loop.select_leaves(gid, rule, self.tree, self.gumbel, slots, targets,
                                       leaves_per_tree, params, self.leaves, planes)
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
            loop.expand_and_backup(gid, self.tree, count, self.leaves,
                                   np.ascontiguousarray(priors, dtype=np.float32),
                                   np.ascontiguousarray(values, dtype=np.float32), params)

    @property
    def failed_expansions(self) -> int:
        """Leaves that could not be expanded for want of room: 0 unless the trees were
        replaced by smaller ones (a test does that on purpose)."""
        return int(self.tree.failed_expansions.sum())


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
    action = int(searcher.search(np.arange(1)).action[0])
    searcher.advance(0, action, game.apply(state, action))
