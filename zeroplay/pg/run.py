"""A policy-gradient run in a folder, with the conventions of ``zeroplay selfplay``'s:
resumable, every file written to a temporary name and renamed, Ctrl-C deferred while an
iteration's files are written.

Files in the run folder:

* ``config.toml``: the run configuration (``zeroplay.pg.config.PGConfig``)
* ``latest.pt``: the learner at the last save; ``best.pt``: the best evaluated network so
  far (tic-tac-toe: by optimal-move rate; else by score against random; less the share of
  games lost to random), the one to use
* ``gen_NNNN.pt``: the snapshots that joined the opponent pool (``gen_0000``: the start)
* ``optimizer.pt``: the optimiser state, so a resumed run trains on seamlessly
* ``metrics.jsonl``: one JSON object per update (iteration)
* ``state.json``: written last at each save, the commit point a resumed run starts from

An iteration is one update; the run saves (and evaluates) every ``evaluation.every``
iterations, so an interrupted run resumes from the last save.
"""

from __future__ import annotations

import copy
import io
import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from games import Game, get_game
from zeroplay.checkpoint import atomic_write_bytes, load_checkpoint, save_checkpoint
from zeroplay.errors import UserError
from zeroplay.network import PolicyValueNet
from zeroplay.pg import algorithms
from zeroplay.pg.config import PGConfig, apply_settings, default_config, from_toml, to_toml
from zeroplay.pg.config import validate as validate_config
from zeroplay.pg.evaluation import PolicyEvaluation, strength_key
from zeroplay.pg.rollouts import play_against_pool
from zeroplay.run import (
    _duration,
    _interrupts_deferred,
    _reached,
    _without_negative_zero,
    _write_text,
)


class PGRunError(UserError):
    """A run folder that cannot be started or resumed (reported in one line)."""


class PGRun:
    def __init__(self, folder: Path, config: PGConfig, quiet: bool = False):
        self.folder = Path(folder)
        self.config = config
        self.game: Game = get_game(config.game)
        self.quiet = quiet
        self.state: dict = {"iteration": 0, "pool": [0], "best_iteration": None,
                            "best_key": None, "seconds": 0.0}
        self.metrics: list[dict] = []
        self.net: PolicyValueNet | None = None
        self.optimizer: torch.optim.Optimizer | None = None
        self.pool: list[PolicyValueNet] = []
        self.evaluation = PolicyEvaluation(self.game, config.evaluation, config.seed)
        self.actors = None  # a3c's actor processes while they run
        self._session_start = time.perf_counter()
        self._seconds_at_start = 0.0
        self.saved_iteration = 0  # what state.json holds: where a resumed run starts
        self._goal = config.iterations  # the iteration run() goes to: evaluated and saved

    # ---- starting and resuming ----------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, algo: str, game: str, settings: dict | None = None,
             quiet: bool = False) -> PGRun:
        """Resume the run in ``folder`` or start one there with ``algo``'s defaults under
        ``settings`` (TOML-shaped; only for a new run)."""
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise PGRunError(f"{folder} is a file, not a run folder")
        config_path = folder / "config.toml"
        if config_path.exists():
            stored = from_toml(config_path.read_text(), str(config_path))
            if stored.algo != algo or stored.game != game:
                raise PGRunError(f"{folder} holds a {stored.algo} run on {stored.game}, not "
                                 f"{algo} on {game}")
            if settings:
                raise PGRunError(f"{folder} already holds a run: settings (--set, --config, "
                                 "--baseline, --seed) only apply to a new run")
            run = cls(folder, stored, quiet)
            run._resume()
            return run
        if folder.exists() and any(folder.iterdir()):
            raise PGRunError(f"{folder} is not empty and holds no run (no config.toml)")
        config = validate_config(apply_settings(default_config(algo, game), settings or {},
                                                "settings"))
        run = cls(folder, config, quiet)
        folder.mkdir(parents=True, exist_ok=True)
        torch.manual_seed(config.seed)
        run.net = PolicyValueNet(run.game, config.network).eval()
        save_checkpoint(run._generation(0), run.net, 0, 0)
        run.pool = [copy.deepcopy(run.net)]
        run.optimizer = algorithms.make_optimizer(run.net, config)
        _write_text(config_path, to_toml(config))
        return run

    def _resume(self) -> None:
        state_path = self.folder / "state.json"
        if state_path.exists():
            self.state = json.loads(state_path.read_text())
        done = self.iteration
        latest = self.folder / ("latest.pt" if done else "gen_0000.pt")
        self.net, _ = load_checkpoint(latest, self.game)
        self.pool = [load_checkpoint(self._generation(g), self.game)[0]
                     for g in self.state["pool"]]
        self.optimizer = algorithms.make_optimizer(self.net, self.config)
        if done and (self.folder / "optimizer.pt").exists():
            self.optimizer.load_state_dict(torch.load(self.folder / "optimizer.pt",
                                                      weights_only=True))
        metrics_path = self.folder / "metrics.jsonl"
        if metrics_path.exists():
            lines = [json.loads(line) for line in metrics_path.read_text().splitlines() if line]
            self.metrics = [m for m in lines if m["iteration"] <= done]
        self._seconds_at_start = float(self.state.get("seconds", 0.0))
        self.saved_iteration = done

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

    def _elapsed(self) -> float:
        """Seconds of training in this run, over all sessions."""
        return self._seconds_at_start + time.perf_counter() - self._session_start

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
                                                cfg.update.symmetries)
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
        record["elapsed"] = self._elapsed()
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
        """The learner, optimiser, best network and metrics; state.json last."""
        iteration = record["iteration"]
        key = strength_key(record["evaluation"])
        best = self.state.get("best_key")
        improved = best is None or key >= best or (self.config.algo == "alphago"
                                                   and record.get("stage") == "value")
        optimizer_bytes = io.BytesIO()
        torch.save(self.optimizer.state_dict(), optimizer_bytes)
        with _interrupts_deferred():
            save_checkpoint(self.folder / "latest.pt", self.net, iteration, iteration,
                            extra={"algo": self.config.algo})
            _reached("saving", iteration)  # the test hook of zeroplay.run
            if improved:
                save_checkpoint(self.folder / "best.pt", self.net, iteration, iteration,
                                extra={"algo": self.config.algo, "strength": key})
                self.state["best_iteration"], self.state["best_key"] = iteration, key
            atomic_write_bytes(self.folder / "optimizer.pt",
                               lambda handle: handle.write(optimizer_bytes.getvalue()))
            _write_text(self.folder / "metrics.jsonl", "".join(
                json.dumps(_without_negative_zero(m)) + "\n" for m in self.metrics))
            self.state["seconds"] = record["elapsed"]
            _write_text(self.folder / "state.json", json.dumps(self.state, indent=1))
            self.saved_iteration = iteration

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
        self._seconds_at_start = float(self.state.get("seconds", 0.0))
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
    if "optimal_rate" in evaluation:
        parts.append(f"optimal {evaluation['optimal_rate']:.1%}")
    parts.append(f"{_duration(elapsed)} ETA {_duration(eta)}")
    return "  ".join(parts)
