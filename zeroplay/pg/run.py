"""A policy-gradient run in a folder, with the run folder of ``zeroplay selfplay``
(``zeroplay.learn.runfolder``): resumable, one command at a time, every file written to a
temporary name and renamed, Ctrl-C deferred while a save's files are written, and
``state.json`` the single commit point.

Files in the run folder (NNNN: the iteration of the save that wrote it):

* ``config.toml``: the run configuration (``zeroplay.pg.config.PGConfig``)
* ``latest_NNNN.pt``, ``optimizer_NNNN.pt``: the learner and its optimiser state at a save
  (a resumed run trains on seamlessly); ``best_NNNN.pt``: the best evaluated network so far
  (tic-tac-toe: by optimal-move rate; else by score against random; less the share of
  games lost to random)
* ``latest.pt``, ``best.pt``: copies of the committed ones, refreshed after each commit (and
  on resume); ``best.pt`` is the one to use
* ``gen_NNNN.pt``: the snapshots that joined the opponent pool (``gen_0000``: the start)
* ``metrics.jsonl``: one JSON object per update (iteration)
* ``config_changes.jsonl``: the settings changed on resume with ``--override-config``
* ``state.json``: written last at each save, the commit point: it names the files above, and
  a resumed run reads only what it names (newer files, from a save that never committed,
  are removed)

An iteration is one update; the run saves (and evaluates) every ``evaluation.every``
iterations, so an interrupted run resumes from the last save.
"""

from __future__ import annotations

import copy
import io
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from zeroplay.games import Game, get_game
from zeroplay.learn import runfolder
from zeroplay.learn.runfolder import RunFolderError, reached
from zeroplay.net.checkpoint import load_checkpoint, save_checkpoint
from zeroplay.net.network import PolicyValueNet
from zeroplay.pg import algorithms
from zeroplay.pg.config import PGConfig, apply_settings, default_config, from_toml, to_toml
from zeroplay.pg.config import validate as validate_config
from zeroplay.pg.evaluation import PolicyEvaluation, strength_key
from zeroplay.pg.rollouts import play_against_pool
from zeroplay.util.files import atomic_write_bytes


class PGRunError(RunFolderError):
    """A run folder that cannot be started or resumed (reported in one line)."""


class PGRun:
    def __init__(self, folder: Path, config: PGConfig, quiet: bool = False):
        self.folder = Path(folder)
        self.config = config
        self.game: Game = get_game(config.game)
        self.quiet = quiet
        self.state: dict = {"iteration": 0, "pool": [0], "best_iteration": None,
                            "best_key": None, "seconds": 0.0, "latest": None,
                            "optimizer": None, "best": None}
        self.metrics: list[dict] = []
        self.net: PolicyValueNet | None = None
        self.optimizer: torch.optim.Optimizer | None = None
        self.pool: list[PolicyValueNet] = []
        self.evaluation = PolicyEvaluation(self.game, config.evaluation, config.seed)
        self.actors = None  # a3c's actor processes while they run
        self.clock = runfolder.RunClock()  # the run's time, over all its sessions
        self._session_start = self.clock.opened  # of run(), for its ETA
        self.saved_iteration = 0  # what state.json holds: where a resumed run starts
        self._goal = config.iterations  # the iteration run() goes to: evaluated and saved

    # ---- starting and resuming ----------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, algo: str, game: str, settings: dict | None = None,
             quiet: bool = False, override_config: bool = False) -> PGRun:
        """Resume the run in ``folder`` or start one there with ``algo``'s defaults under
        ``settings`` (TOML-shaped). A resumed run keeps its recorded configuration: settings
        that give another are refused, or with ``override_config`` applied and recorded
        (``zeroplay.learn.runfolder.check_resumed_config``)."""
        folder = Path(folder)
        recorded = runfolder.recorded_config(folder, PGRunError)
        if recorded is not None:
            stored = from_toml(recorded, str(folder / runfolder.CONFIG_FILE))
            if stored.algo != algo or stored.game != game:
                raise PGRunError(f"{folder} holds a {stored.algo} run on {stored.game}, not "
                                 f"{algo} on {game}")
            if settings:  # the configuration these settings would start a run with
                given = validate_config(apply_settings(default_config(algo, game), settings,
                                                       "settings"))
                stored = runfolder.check_resumed_config(folder, stored, given, override_config,
                                                        to_toml, error=PGRunError)
            run = cls(folder, stored, quiet)
            run._resume()
            return run
        config = validate_config(apply_settings(default_config(algo, game), settings or {},
                                                "settings"))
        run = cls(folder, config, quiet)
        folder.mkdir(parents=True, exist_ok=True)
        torch.manual_seed(config.seed)
        run.net = PolicyValueNet(run.game, config.network).eval()
        save_checkpoint(run._generation(0), run.net, 0, 0)
        run.pool = [copy.deepcopy(run.net)]
        run.optimizer = algorithms.make_optimizer(run.net, config)
        runfolder.write_text(folder / runfolder.CONFIG_FILE, to_toml(config))
        return run

    def _resume(self) -> None:
        """Read what ``state.json`` commits to, and nothing newer."""
        stored = runfolder.read_state(self.folder)
        if stored is not None:
            # A run from before versioned files: latest.pt and optimizer.pt, best.pt alone.
            self.state = {**self.state, "latest": "latest.pt", "optimizer": "optimizer.pt",
                          "best": None, **stored}
        done = self.iteration
        latest = (runfolder.require_file(self.folder, self.state["latest"], "the learner",
                                         PGRunError) if done else self._generation(0))
        self.net, _ = load_checkpoint(latest, self.game)
        self.pool = [load_checkpoint(self._generation(g), self.game)[0]
                     for g in self.state["pool"]]
        self.optimizer = algorithms.make_optimizer(self.net, self.config)
        if done:  # training on with a fresh optimiser would silently be another run
            path = runfolder.require_file(self.folder, self.state["optimizer"],
                                          "the optimiser state", PGRunError)
            self.optimizer.load_state_dict(torch.load(path, weights_only=True))
        self.metrics = runfolder.read_jsonl(self.folder / runfolder.METRICS_FILE, up_to=done)
        self.clock.resume(self.state.get("seconds", 0.0))
        self.saved_iteration = done
        if stored is not None:
            self._after_commit()  # a crash after the last commit may have left these undone

    @property
    def iteration(self) -> int:
        return int(self.state["iteration"])

    @property
    def target(self) -> int:
        """The iteration the configuration ends at (alphago: its RL updates, then one
        iteration for the value network)."""
        if self.config.algo == "alphago":
            return self.config.alphago.rl_iterations + 1
        return self.config.iterations

    def _generation(self, iteration: int) -> Path:
        return self.folder / f"gen_{iteration:04d}.pt"

    # ---- one iteration --------------------------------------------------------------------
    def step(self) -> dict:
        cfg = self.config
        iteration = self.iteration + 1
        rng = np.random.default_rng(cfg.seed * 1_000_003 + iteration)
        started = time.perf_counter()
        if cfg.algo == "alphago" and iteration > cfg.alphago.rl_iterations:
            from zeroplay.pg.alphago import train_value_network

            record = {"stage": "value", **train_value_network(self.game, self.net, cfg, rng)}
        elif cfg.algo == "a3c":
            record = self._actors().apply_gradient(self.net, self.optimizer)
        else:
            opponents = [*self.pool, self.net]
            batch, outcomes = play_against_pool(self.game, self.net, opponents,
                                                cfg.update.games_per_update, rng,
                                                cfg.pool.random_moves,
                                                cfg.update.symmetries,
                                                cfg.pool.random_opening)
            play_seconds = time.perf_counter() - started
            record = {"vs_pool": outcomes.as_dict(),
                      **algorithms.update(self.net, self.optimizer, batch, cfg, rng),
                      "play_seconds": play_seconds}
        record = {"iteration": iteration, **record,
                  "seconds": time.perf_counter() - started}
        if cfg.algo != "a3c" and iteration % cfg.pool.every == 0:
            self._add_to_pool(iteration)
        if iteration % cfg.evaluation.every == 0 or iteration == self._goal:
            record["evaluation"] = self.evaluation.measure(self.net)
        record["elapsed"] = self.clock.seconds()
        self.metrics.append(record)
        self.state["iteration"] = iteration
        if "evaluation" in record:
            self._save(record)
        return record

    def _add_to_pool(self, iteration: int) -> None:
        save_checkpoint(self._generation(iteration), self.net, iteration, iteration)
        self.pool.append(copy.deepcopy(self.net))
        self.state["pool"] = [*self.state["pool"], iteration]
        keep = self.config.pool.size
        if len(self.pool) > keep:
            self.pool = self.pool[len(self.pool) - keep:] if keep else []
            self.state["pool"] = self.state["pool"][len(self.state["pool"]) - keep:] \
                if keep else []

    def _actors(self):
        if self.actors is None:
            from zeroplay.pg.a3c import A3CActors

            self.actors = A3CActors(self.game, self.config, self.net, self.iteration)
        return self.actors

    def _save(self, record: dict) -> None:
        """The learner, optimiser and best network under this save's own names (no committed
        file is overwritten), the metrics, then state.json naming them: the commit. A crash
        before it leaves the last save as it was; after it, the resumed run redoes what
        follows (``_after_commit``). Test hooks (``zeroplay.learn.runfolder.reached``):
        saving:network / saving / best / optimizer / metrics / state / publish / cleanup."""
        iteration = record["iteration"]
        key = strength_key(record["evaluation"])
        best = self.state.get("best_key")
        improved = best is None or key >= best or (self.config.algo == "alphago"
                                                   and record.get("stage") == "value")
        optimizer_bytes = io.BytesIO()
        torch.save(self.optimizer.state_dict(), optimizer_bytes)
        state = {**self.state, "latest": f"latest_{iteration:04d}.pt",
                 "optimizer": f"optimizer_{iteration:04d}.pt", "seconds": record["elapsed"]}
        with runfolder.interrupts_deferred():
            reached("saving:network", iteration)
            save_checkpoint(self.folder / state["latest"], self.net, iteration, iteration,
                            extra={"algo": self.config.algo})
            reached("saving", iteration)  # the point of the SIGINT test
            reached("saving:best", iteration)
            if improved:
                state.update(best=f"best_{iteration:04d}.pt", best_iteration=iteration,
                             best_key=key)
                save_checkpoint(self.folder / state["best"], self.net, iteration, iteration,
                                extra={"algo": self.config.algo, "strength": key})
            reached("saving:optimizer", iteration)
            atomic_write_bytes(self.folder / state["optimizer"],
                               lambda handle: handle.write(optimizer_bytes.getvalue()))
            reached("saving:metrics", iteration)
            runfolder.write_jsonl(self.folder / runfolder.METRICS_FILE, self.metrics)
            reached("saving:state", iteration)
            runfolder.commit(self.folder, state)
            self.state, self.saved_iteration = state, iteration
            reached("saving:publish", iteration)
            self._after_commit()

    def _after_commit(self) -> None:
        """What follows from the committed state: ``latest.pt`` and ``best.pt`` copies of
        the files it names, and no file it no longer names (older saves, those of a save
        that never committed, the pre-versioning ``optimizer.pt``, temporary files)."""
        state = self.state
        runfolder.copy_file(self.folder / state["latest"], self.folder / "latest.pt")
        if state["best"]:  # else (a run from before versioned files) best.pt is the best
            runfolder.copy_file(self.folder / state["best"], self.folder / "best.pt")
        reached("saving:cleanup", self.iteration)
        runfolder.remove_files_not_named(self.folder, ("latest_*.pt", "best_*.pt", "optimizer*.pt"),
                                         {state["latest"], state["optimizer"], state["best"]})
        runfolder.remove_temporary_files(self.folder)

    def run(self, iterations: int | None = None, minutes: float | None = None) -> None:
        """Iterate up to ``iterations`` (default: the configuration's), or until ``minutes``
        of this session have passed (stopping at a save), one summary line per save."""
        target = iterations or self.target
        if self.config.algo == "alphago":  # its stages fix its length
            target = min(target, self.target)
        self._goal = target
        first = self.iteration
        deadline = None if minutes is None else time.perf_counter() + 60.0 * minutes
        self._session_start = time.perf_counter()
        try:
            with tqdm(total=target, initial=first, desc=f"{self.config.algo}", unit="update",
                      leave=False, disable=self.quiet or None, dynamic_ncols=True) as bar:
                while self.iteration < target:
                    record = self.step()
                    bar.update(1)
                    if "evaluation" not in record:
                        continue
                    if not self.quiet:
                        session = time.perf_counter() - self._session_start
                        eta = session / (self.iteration - first) * (target - self.iteration)
                        tqdm.write(summary_line(record, target, record["elapsed"], eta))
                    if deadline is not None and time.perf_counter() >= deadline:
                        break
        finally:
            if self.actors is not None:
                self.actors.stop()
                self.actors = None


def summary_line(record: dict, target: int, elapsed: float, eta: float) -> str:
    """One saved iteration in a line: losses, entropy, KL, strength, time."""
    parts = [f"iter {record['iteration']}/{target}"]
    if "policy_loss" in record:
        parts.append(f"loss {record['policy_loss']:.3f}/{record['value_loss']:.3f}")
        parts.append(f"H {record['entropy']:.2f} KL {record['kl']:.4f}")
    if "vs_pool" in record:
        parts.append(f"pool {record['vs_pool']['score']:.2f}")
    if record.get("stage") == "value":
        parts.append(f"value net mse {record['value_loss']:.3f}")
    evaluation = record.get("evaluation", {})
    for name in ("random", "perfect"):
        match = evaluation.get(f"vs_{name}")
        if match:
            parts.append(f"{name} {match['wins']}-{match['draws']}-{match['losses']}")
    if "exact_vs_random" in evaluation:
        parts.append(f"loses to random {evaluation['exact_vs_random']['losses']:.2%}")
    if "optimal_rate" in evaluation:
        parts.append(f"optimal {evaluation['optimal_rate']:.1%}")
    parts.append(f"{runfolder.duration(elapsed)} ETA {runfolder.duration(eta)}")
    return "  ".join(parts)
