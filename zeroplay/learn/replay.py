"""The replay buffer: the samples of recent iterations, one file each, in a window that grows
with the data (KataGo's rule), with a held-out slice of recent games for over-fitting checks.

Each iteration's samples are written once, to ``samples/NNNN.npz`` (NNNN: the iteration),
and never rewritten; the run's ``state.json`` names the iterations the window holds, so a
file left by an iteration that never committed is ignored (and overwritten when it is
played again).

Reanalysis (``zeroplay.learn.reanalyse``) gives some rows new targets; those are kept beside
the samples, never in their files: ``samples/reanalysis_NNNN.npz`` holds iteration NNNN's new
targets, and a loaded window applies the files ``state.json`` names in order, so the window a
resumed run reads is the one it committed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zeroplay.games import STATE_SIZE
from zeroplay.games.base import PLY
from zeroplay.learn.samples import Samples
from zeroplay.util.files import atomic_write_bytes

SAMPLES_FOLDER = "samples"


def window_size(positions_seen: int, min_positions: int, exponent: float,
                scale: float) -> int:
    """KataGo's replay window for ``positions_seen`` positions generated so far: all of them
    up to ``min_positions`` (c), then ``c * (1 + scale * ((N / c) ** exponent - 1) /
    exponent)``, which grows like ``N ** exponent``: old data leaves more slowly as the run
    goes on, but does leave."""
    if positions_seen <= min_positions:
        return positions_seen
    c = float(min_positions)
    return int(c * (1.0 + scale * ((positions_seen / c) ** exponent - 1.0) / exponent))


def held_out_rows(samples: Samples, every: int) -> np.ndarray:
    """The rows of every ``every``-th game (by game index; 0: none): whole games, so that no
    training position shares a game with a held-out one."""
    if every <= 0:
        return np.zeros(len(samples), dtype=np.bool_)
    return samples.game % every == every - 1


def write_samples(path: Path, samples: Samples) -> None:
    def write(handle):
        np.savez(handle, **{name: getattr(samples, name) for name in Samples.field_names()})
    atomic_write_bytes(path, write)


def read_samples(path: Path) -> Samples:
    with np.load(path) as data:
        return _from_arrays(data)


def _from_arrays(data) -> Samples:
    n = len(data["value"])
    # Files written before search values / game indices were recorded.
    search_value = data["search_value"] if "search_value" in data else data["value"]
    game = data["game"] if "game" in data else np.zeros(n, dtype=np.int32)
    if "state" in data:
        state = data["state"]
    else:  # no state recorded: no game restarts there (ply -1 marks it)
        state = np.zeros((n, STATE_SIZE), dtype=np.int64)
        state[:, PLY] = -1
    end_ply = data["end_ply"] if "end_ply" in data else np.full(n, -1, dtype=np.int16)
    return Samples(planes=data["planes"], legal=data["legal"], ply=data["ply"],
                   policy=data["policy"], value=data["value"], search_value=search_value,
                   game=game, state=state, end_ply=end_ply)


@dataclass
class Reanalysis:
    """New targets for some rows of the window: row ``rows[i]`` of iteration ``source[i]``'s
    training samples gets ``policy[i]`` and ``search_value[i]``."""

    source: np.ndarray  # (n,) int64: the iteration whose samples the row belongs to
    rows: np.ndarray  # (n,) int64: the row in that iteration's training samples
    policy: np.ndarray  # (n, actions) float32
    search_value: np.ndarray  # (n,) float32

    def __len__(self) -> int:
        return len(self.rows)


def write_reanalysis(path: Path, reanalysis: Reanalysis) -> None:
    def write(handle):
        np.savez(handle, source=reanalysis.source, rows=reanalysis.rows,
                 policy=reanalysis.policy, search_value=reanalysis.search_value)
    atomic_write_bytes(path, write)


def read_reanalysis(path: Path) -> Reanalysis:
    with np.load(path) as data:
        return Reanalysis(source=data["source"], rows=data["rows"], policy=data["policy"],
                          search_value=data["search_value"])


@dataclass
class Part:
    """One iteration's samples: those trained on, and its held-out games."""

    iteration: int
    train: Samples
    held_out: Samples

    def __len__(self) -> int:
        return len(self.train) + len(self.held_out)


class ReplayBuffer:
    """The window of recent iterations' samples (oldest first) and their held-out games.

    ``window(positions_seen)`` gives the positions to keep; whole iterations leave, oldest
    first, while the rest still fill the window (the newest always stays).
    ``max_iterations`` (0: no limit) also drops iterations older than that many.
    """

    def __init__(self, min_positions: int, exponent: float = 0.75, scale: float = 0.4,
                 max_iterations: int = 0, held_out_every: int = 0,
                 held_out_iterations: int = 4):
        self.min_positions = min_positions
        self.exponent = exponent
        self.scale = scale
        self.max_iterations = max_iterations
        self.held_out_every = held_out_every
        self.held_out_iterations = held_out_iterations
        self.parts: list[Part] = []
        # (iteration, its new targets), oldest first: those that still touch the window
        self.reanalyses: list[tuple[int, Reanalysis]] = []
        self.positions_seen = 0  # every position ever added, evicted or not
        self._train: Samples | None = None  # the concatenation, rebuilt when parts change

    # ---- contents -----------------------------------------------------------------------
    def add(self, iteration: int, samples: Samples) -> None:
        """Add an iteration's samples (its held-out games set aside), then evict."""
        held = held_out_rows(samples, self.held_out_every)
        self.parts.append(Part(iteration, samples.select(~held), samples.select(held)))
        self.positions_seen += len(samples)
        self._train = None
        self.evict()

    def window(self) -> int:
        return window_size(self.positions_seen, self.min_positions, self.exponent, self.scale)

    def evict(self) -> None:
        limit = self.window()
        newest = self.parts[-1].iteration if self.parts else 0
        while len(self.parts) > 1 and (
            sum(len(p) for p in self.parts[1:]) >= limit
            or (self.max_iterations and self.parts[0].iteration <= newest - self.max_iterations)
        ):
            self.parts.pop(0)
            self._train = None
        oldest = self.parts[0].iteration if self.parts else 0
        self.reanalyses = [(i, r) for i, r in self.reanalyses
                           if len(r) and int(r.source.max()) >= oldest]

    def draw_for_reanalysis(self, count: int, rng: np.random.Generator
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Up to ``count`` distinct training rows of the window that recorded their state,
        drawn uniformly: their iterations, their rows in those iterations' training samples
        and their states."""
        sources, rows = [], []
        for part in self.parts:
            usable = np.flatnonzero(part.train.state[:, PLY] >= 0)
            sources.append(np.full(len(usable), part.iteration, dtype=np.int64))
            rows.append(usable.astype(np.int64))
        if not rows:
            return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                    np.zeros((0, STATE_SIZE), dtype=np.int64))
        source, row = np.concatenate(sources), np.concatenate(rows)
        picks = np.sort(rng.choice(len(row), size=min(count, len(row)), replace=False))
        source, row = source[picks], row[picks]
        states = np.zeros((len(row), STATE_SIZE), dtype=np.int64)
        for part in self.parts:
            mine = source == part.iteration
            states[mine] = part.train.state[row[mine]]
        return source, row, states

    def reanalysed(self, iteration: int, reanalysis: Reanalysis) -> None:
        """Give rows of the window the new targets iteration ``iteration`` found for them."""
        self._apply(reanalysis)
        self.reanalyses.append((iteration, reanalysis))

    def _apply(self, reanalysis: Reanalysis) -> None:
        for part in self.parts:
            mine = reanalysis.source == part.iteration
            if mine.any():
                part.train.policy[reanalysis.rows[mine]] = reanalysis.policy[mine]
                part.train.search_value[reanalysis.rows[mine]] = reanalysis.search_value[mine]
        self._train = None

    @property
    def iterations(self) -> list[int]:
        return [p.iteration for p in self.parts]

    @property
    def training(self) -> Samples:
        """Every sample of the window that is not held out."""
        if self._train is None:
            self._train = Samples.concat([p.train for p in self.parts])
        return self._train

    @property
    def held_out(self) -> Samples | None:
        """The held-out games of the newest ``held_out_iterations`` iterations (None if
        none)."""
        parts = [p.held_out for p in self.parts[-self.held_out_iterations:] if len(p.held_out)]
        return Samples.concat(parts) if parts else None

    def __len__(self) -> int:
        return len(self.training)

    # ---- files --------------------------------------------------------------------------
    @staticmethod
    def path(folder: Path, iteration: int) -> Path:
        return Path(folder) / SAMPLES_FOLDER / f"{iteration:04d}.npz"

    @staticmethod
    def reanalysis_path(folder: Path, iteration: int) -> Path:
        return Path(folder) / SAMPLES_FOLDER / f"reanalysis_{iteration:04d}.npz"

    def save(self, folder: Path) -> None:
        """Write the newest iteration's file (over any that an uncommitted try left), and
        any other without one (a legacy buffer's); older files were written when new. The
        same for the reanalyses' files."""
        for part in self.parts:
            path = self.path(folder, part.iteration)
            if part is self.parts[-1] or not path.exists():
                path.parent.mkdir(exist_ok=True)
                # In a run, before any reanalysis reaches it (the next iteration's), so
                # the file holds the targets its games recorded; a loaded window applies
                # the reanalyses again in order either way.
                write_samples(path, Samples.concat([part.train, part.held_out]))
        newest = self.parts[-1].iteration if self.parts else 0
        for iteration, reanalysis in self.reanalyses:
            path = self.reanalysis_path(folder, iteration)
            if iteration == newest or not path.exists():
                path.parent.mkdir(exist_ok=True)
                write_reanalysis(path, reanalysis)

    def state(self) -> dict:
        """What ``state.json`` records of the buffer."""
        state = {"iterations": self.iterations, "positions_seen": self.positions_seen}
        if self.reanalyses:
            state["reanalysed"] = [iteration for iteration, _ in self.reanalyses]
        return state

    def load(self, folder: Path, state: dict) -> None:
        """The buffer ``state`` (from ``state.json``) names, read from its files."""
        self.parts = []
        for iteration in state["iterations"]:
            samples = read_samples(self.path(folder, iteration))
            held = held_out_rows(samples, self.held_out_every)
            self.parts.append(Part(iteration, samples.select(~held), samples.select(held)))
        self.positions_seen = int(state["positions_seen"])
        self._train = None
        self.reanalyses = []
        for iteration in state.get("reanalysed", []):
            self.reanalysed(iteration, read_reanalysis(self.reanalysis_path(folder, iteration)))

    def load_legacy(self, path: Path) -> None:
        """A ``replay.npz`` of the runs before per-iteration files (one file with a
        ``generation`` column, no held-out games): split into its iterations."""
        with np.load(path) as data:
            samples, generation = _from_arrays(data), data["generation"]
        self.parts = [Part(int(g), samples.select(generation == g),
                           samples.select(np.zeros(0, dtype=np.int64)))
                      for g in np.unique(generation)]
        self.positions_seen = len(samples)
        self._train = None

    def remove_stale_files(self, folder: Path) -> None:
        """Delete the sample files of iterations the window no longer holds (after the
        commit, so that a crash before it still finds every file it names)."""
        directory = Path(folder) / SAMPLES_FOLDER
        if not directory.exists():
            return
        keep = {self.path(folder, i).name for i in self.iterations}
        keep |= {self.reanalysis_path(folder, i).name for i, _ in self.reanalyses}
        for path in directory.glob("reanalysis_*.npz"):
            if path.name not in keep:
                path.unlink()
        for path in directory.glob("*.npz"):
            if path.name not in keep and path.stem.isdigit() and int(path.stem) < max(
                    self.iterations, default=0):
                path.unlink()
