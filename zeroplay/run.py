"""A self-play run in a folder: self-play, training, gating, checkpoints; resumable.

Files in the run folder (every one written to a temporary name, then renamed):

* ``config.toml``: the run configuration (``RunConfig``)
* ``gen_NNNN.pt``: the network of each generation; ``best.pt``: the current best
* ``optimizer.pt``: optimiser state, so a resumed run trains on seamlessly
* ``replay.npz``: the replay buffer (samples of the last ``window_generations`` iterations)
* ``metrics.jsonl``: one JSON object per iteration
* ``state.json``: written last in each iteration, the commit point of a consistent state
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import threading
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from games import Game, get_game
from zeroplay.agents import SearchAgent, make_agent
from zeroplay.arena import play_match
from zeroplay.checkpoint import atomic_write_bytes, load_checkpoint, save_checkpoint
from zeroplay.config import SearchConfig
from zeroplay.errors import UserError
from zeroplay.evaluation import load_positions, raw_network_mistake_rate
from zeroplay.network import NetworkEvaluator, PolicyValueNet, compute_dtype
from zeroplay.runconfig import RunConfig, from_toml, to_toml, validate
from zeroplay.selfplay import Samples, play_games
from zeroplay.training import make_optimizer, train


class RunError(UserError):
    """A run folder that cannot be started or resumed (reported in one line)."""


# Test hook: "PHASE:ITERATION" (e.g. "training:2", "saving:2") makes the run send itself
# SIGINT when it reaches that point, so interrupt tests do not depend on timing.
INTERRUPT_AT_ENV = "ZEROPLAY_INTERRUPT_AT"


def _reached(phase: str, iteration: int) -> None:
    if os.environ.get(INTERRUPT_AT_ENV) == f"{phase}:{iteration}":
        os.kill(os.getpid(), signal.SIGINT)


@contextlib.contextmanager
def _interrupts_deferred():
    """Hold Ctrl-C and SIGTERM until the block ends, then stop: the files of an iteration are
    written as a whole or not at all (a kill -9 can still cut in; see state.json)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: received.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if received:
        raise KeyboardInterrupt


def _without_negative_zero(value):
    """``value`` with every -0.0 made 0.0 (adding +0.0 does that and nothing else)."""
    if isinstance(value, float):
        return value + 0.0
    if isinstance(value, dict):
        return {key: _without_negative_zero(v) for key, v in value.items()}
    if isinstance(value, list | tuple):
        return [_without_negative_zero(v) for v in value]
    return value


def _write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, lambda handle: handle.write(text.encode()))


def _save_buffer(path: Path, buffer: Samples, generation: np.ndarray) -> None:
    def write(handle):
        np.savez(handle, generation=generation,
                 **{name: getattr(buffer, name) for name in Samples.FIELDS})
    atomic_write_bytes(path, write)


def _load_buffer(path: Path) -> tuple[Samples, np.ndarray]:
    with np.load(path) as data:
        # Buffers written before search values were recorded: the outcome stands in.
        search_value = data["search_value"] if "search_value" in data else data["value"]
        samples = Samples(data["planes"], data["legal"], data["policy"], data["value"],
                          data["ply"], search_value)
        return samples, data["generation"]


def gating_agent(game: Game, net: PolicyValueNet, simulations: int, seed: int,
                 precision: str = "auto", search: str = "puct",
                 max_considered_actions: int = 16) -> SearchAgent:
    config = SearchConfig(simulations=simulations, search=search,
                          max_considered_actions=max_considered_actions)
    return SearchAgent(game, NetworkEvaluator(net, precision=precision), config, seed,
                       name="network")


class Run:
    def _search_mode(self) -> dict:
        """Gating and evaluation agents search as self-play does (PUCT or Gumbel)."""
        sp = self.config.selfplay
        return {"search": sp.search, "max_considered_actions": sp.max_considered_actions}

    def __init__(self, folder: Path, config: RunConfig, device: torch.device, quiet: bool,
                 precision: str = "auto"):
        self.folder = Path(folder)
        self.config = config
        self.game = get_game(config.game)
        self.device = device
        self.precision = precision  # for the network's inference and training passes
        self.dtype = compute_dtype(device, precision)
        self.quiet = quiet
        self.state = {"iteration": 0, "best_generation": 0, "training_step": 0,
                      "elo": {"0": 0.0}}
        self.metrics: list[dict] = []
        self._target: int | None = None  # the iteration run() goes to, for progress bars
        self._positions = None  # the labelled positions of the ground truth, once loaded
        self.buffer: Samples | None = None
        self.buffer_generation = np.zeros(0, dtype=np.int32)
        # Built now so that a bad opponent spec fails before any training.
        opponent = config.evaluation.opponent
        self.reference = make_agent(opponent, self.game, seed=1) if opponent else None

    # ---- starting and resuming ----------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, game: str, config: RunConfig | None, device: torch.device,
             quiet: bool = False, init: Path | None = None, precision: str = "auto") -> Run:
        """Resume the run in ``folder``, or start one there (from the weights of the
        checkpoint ``init`` when given, whose architecture then replaces the configured)."""
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise RunError(f"{folder} is a file, not a run folder")
        config_path = folder / "config.toml"
        if config_path.exists():
            stored = from_toml(config_path.read_text(), game)
            run = cls(folder, stored, device, quiet, precision)
            run._resume()
            return run
        if folder.exists() and any(folder.iterdir()):
            raise RunError(f"{folder} is not empty and holds no run (no config.toml)")
        start_net = None
        if init is not None:
            start_net, _ = load_checkpoint(init, get_game(game))
            config = replace(config, network=start_net.config)
        # Everything that can refuse the run does so before the folder exists.
        run = cls(folder, validate(config), device, quiet, precision)
        folder.mkdir(parents=True, exist_ok=True)
        if start_net is not None:
            save_checkpoint(run._checkpoint(0), start_net, 0, 0, extra={"init": str(init)})
            run._publish_best(0)
        _write_text(config_path, to_toml(config))
        return run

    def _resume(self) -> None:
        state_path = self.folder / "state.json"
        if not state_path.exists():
            return  # interrupted before the first iteration finished: start afresh
        self.state = json.loads(state_path.read_text())
        done = self.state["iteration"]
        metrics_path = self.folder / "metrics.jsonl"
        if metrics_path.exists():
            lines = [json.loads(line) for line in metrics_path.read_text().splitlines() if line]
            self.metrics = [m for m in lines if m["iteration"] <= done]
        if (self.folder / "replay.npz").exists():
            self.buffer, self.buffer_generation = _load_buffer(self.folder / "replay.npz")

    @property
    def iteration(self) -> int:
        return int(self.state["iteration"])

    def _log(self, text: str) -> None:
        if not self.quiet:
            tqdm.write(text)

    def _label(self, iteration: int) -> str:
        return f"iter {iteration}/{self._target}" if self._target else f"iter {iteration}"

    def _bar(self, total: int, desc: str):
        return tqdm(total=total, desc=desc, leave=False, disable=self.quiet or None,
                    unit="", dynamic_ncols=True)

    # ---- networks -------------------------------------------------------------------------
    def _checkpoint(self, generation: int) -> Path:
        return self.folder / f"gen_{generation:04d}.pt"

    def _publish_best(self, generation: int) -> None:
        """Copy a generation's checkpoint to ``best.pt`` (atomically, like every file here)."""
        data = self._checkpoint(generation).read_bytes()
        atomic_write_bytes(self.folder / "best.pt", lambda handle: handle.write(data))

    def _latest_and_best(self) -> tuple[PolicyValueNet, PolicyValueNet]:
        if self.iteration == 0 and not self._checkpoint(0).exists():
            torch.manual_seed(self.config.seed)
            net = PolicyValueNet(self.game, self.config.network)
            save_checkpoint(self._checkpoint(0), net, 0, 0)
            self._publish_best(0)
        latest, _ = load_checkpoint(self._checkpoint(self.iteration), self.game, self.device)
        best, _ = load_checkpoint(self._checkpoint(self.state["best_generation"]), self.game,
                                  self.device)
        return latest, best

    # ---- one iteration --------------------------------------------------------------------
    def step(self) -> dict:
        cfg = self.config
        iteration = self.iteration + 1
        seed = cfg.seed * 1_000_003 + iteration
        rng = np.random.default_rng(seed)
        latest, best = self._latest_and_best()
        started = time.perf_counter()
        label = self._label(iteration)

        # 1. self-play with the best network
        _reached("selfplay", iteration)
        evaluator = NetworkEvaluator(best, self.device, self.precision)
        with self._bar(cfg.selfplay.games_per_iteration, f"{label} self-play") as bar:
            samples, play_stats = play_games(self.game, evaluator, cfg.selfplay, seed,
                                             on_game_end=lambda: bar.update(1))

        # 2. replay buffer: a window over recent generations
        generation_tags = np.full(len(samples), iteration, dtype=np.int32)
        if self.buffer is None:
            self.buffer, self.buffer_generation = samples, generation_tags
        else:
            self.buffer = Samples.concat([self.buffer, samples])
            self.buffer_generation = np.concatenate([self.buffer_generation, generation_tags])
        keep = self.buffer_generation > iteration - cfg.training.window_generations
        self.buffer = self.buffer.select(keep)
        self.buffer_generation = self.buffer_generation[keep]

        # 3. training continues from the latest network
        optimizer = make_optimizer(latest, cfg.training)
        opt_path = self.folder / "optimizer.pt"
        if opt_path.exists():
            optimizer.load_state_dict(torch.load(opt_path, map_location=self.device,
                                                 weights_only=True))
        train_start = time.perf_counter()
        _reached("training", iteration)
        with self._bar(cfg.training.steps_per_iteration, f"{label} training") as bar:
            train_stats = train(latest, optimizer, self.game, self.buffer, cfg.training,
                                iteration, rng, on_step=lambda: bar.update(1),
                                dtype=self.dtype)
        train_seconds = time.perf_counter() - train_start
        step = self.state["training_step"] + train_stats.steps

        # 4. gating: the new network against the best
        arena_start = time.perf_counter()
        _reached("gating", iteration)
        gate = cfg.gating
        with self._bar(gate.games, f"{label} arena") as bar:
            result = play_match(
                self.game,
                gating_agent(self.game, latest, gate.simulations, seed, self.precision,
                             **self._search_mode()),
                gating_agent(self.game, best, gate.simulations, seed + 1, self.precision,
                             **self._search_mode()),
                gate.games, opening_plies=gate.opening_moves, seed=seed,
                on_game_end=lambda: bar.update(1),
            )
        evaluation = None
        ev = cfg.evaluation
        if self.reference is not None and ev.games > 0 and iteration % ev.every == 0:
            with self._bar(ev.games, f"{label} vs {ev.opponent}") as bar:
                evaluation = play_match(
                    self.game,
                    gating_agent(self.game, latest, ev.simulations, cfg.seed, self.precision,
                             **self._search_mode()),
                    self.reference, ev.games, opening_plies=gate.opening_moves,
                    seed=cfg.seed, on_game_end=lambda: bar.update(1),
                )  # the same openings every time: comparable across generations
        arena_seconds = time.perf_counter() - arena_start
        ground_truth = self._ground_truth(latest, iteration)
        promoted = gate.always_promote or result.score >= gate.threshold
        best_generation = self.state["best_generation"]
        elo = dict(self.state["elo"])
        elo[str(iteration)] = elo[str(best_generation)] + result.chain_elo

        if promoted:
            best_generation = iteration
        record = {
            "iteration": iteration,
            "generation": iteration,
            "best_generation": best_generation,
            "promoted": promoted,
            "policy_loss": train_stats.policy_loss,
            "value_loss": train_stats.value_loss,
            "value_loss_by_stage": train_stats.value_loss_by_stage,
            "policy_entropy": train_stats.policy_entropy,
            "target_entropy": train_stats.target_entropy,
            "learning_rate": train_stats.learning_rate,
            "training_steps": step,
            "samples_seen": step * cfg.training.batch_size,
            "buffer_size": len(self.buffer),
            "selfplay": {**asdict(play_stats),
                         "games_per_second": play_stats.games_per_second,
                         "positions_per_second": play_stats.positions_per_second},
            "arena": result.as_dict(),
            "evaluation": evaluation and {"opponent": ev.opponent,
                                          "simulations": ev.simulations,
                                          **evaluation.as_dict()},
            "ground_truth": ground_truth,
            "elo": elo[str(iteration)],
            "seconds": {"selfplay": play_stats.seconds, "training": train_seconds,
                        "arena": arena_seconds, "total": time.perf_counter() - started},
        }
        with _interrupts_deferred():
            self._save(record, latest, optimizer, elo)
        return record

    def _ground_truth(self, net: PolicyValueNet, iteration: int) -> dict | None:
        """The raw network's mistake rate on the game's labelled positions, when due (None
        when not, or when the game has no labelled set)."""
        ev = self.config.evaluation
        if not ev.ground_truth_every or iteration % ev.ground_truth_every:
            return None
        if self._positions is None:
            try:
                positions = load_positions(self.game)
            except UserError as error:
                self._log(f"no ground truth in the metrics: {error}")
                self._positions = False
                return None
            limit = ev.ground_truth_positions
            self._positions = positions.head(limit) if limit else positions
        if self._positions is False:
            return None
        started = time.perf_counter()
        evaluator = NetworkEvaluator(net, self.device, self.precision)
        result = raw_network_mistake_rate(evaluator, self.game, self._positions)
        result["seconds"] = time.perf_counter() - started
        return result

    def _save(self, record: dict, latest: PolicyValueNet, optimizer, elo: dict) -> None:
        """Write an iteration's files: checkpoints and buffer first, state.json last (the
        commit point that a resumed run starts from)."""
        iteration = record["iteration"]
        save_checkpoint(self._checkpoint(iteration), latest, iteration,
                        record["training_steps"], extra={"elo": elo[str(iteration)]})
        optimizer_bytes = io.BytesIO()
        torch.save(optimizer.state_dict(), optimizer_bytes)
        atomic_write_bytes(self.folder / "optimizer.pt",
                           lambda handle: handle.write(optimizer_bytes.getvalue()))
        _reached("saving", iteration)
        if record["promoted"]:
            self._publish_best(iteration)
        _save_buffer(self.folder / "replay.npz", self.buffer, self.buffer_generation)
        self.metrics.append(record)
        _write_text(self.folder / "metrics.jsonl",
                    "".join(json.dumps(_without_negative_zero(m)) + "\n" for m in self.metrics))
        self.state = {"iteration": iteration, "best_generation": record["best_generation"],
                      "training_step": record["training_steps"], "elo": elo}
        _write_text(self.folder / "state.json", json.dumps(self.state, indent=1))

    def run(self, iterations: int) -> None:
        """Iterate until the run has ``iterations``, one summary line after each."""
        started, first = time.perf_counter(), self.iteration
        self._target = iterations
        while self.iteration < iterations:
            record = self.step()
            elapsed = time.perf_counter() - started
            eta = elapsed / (self.iteration - first) * (iterations - self.iteration)
            self._log(summary_line(record, iterations, elapsed, eta))


def _duration(seconds: float) -> str:
    minutes, seconds = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{seconds:02d}s"


def summary_line(record: dict, target: int, elapsed: float, eta: float) -> str:
    """One iteration in under 120 characters: progress, data, losses, gating, strength,
    time."""
    play, arena = record["selfplay"], record["arena"]
    parts = [
        f"iter {record['iteration']}/{target}",
        f"{play['positions_per_second']:.0f} pos/s",
        f"loss {record['policy_loss']:.3f}/{record['value_loss']:.3f}",  # policy/value
        f"arena {arena['wins']}-{arena['draws']}-{arena['losses']} "
        + ("promoted" if record["promoted"] else f"kept {record['best_generation']}"),
    ]
    evaluation = record.get("evaluation")
    if evaluation:
        parts.append(f"vs {evaluation['opponent']} {evaluation['score']:.2f}")
    truth = record.get("ground_truth")
    if truth:
        parts.append(f"optimal {1 - truth['mistake_rate']:.1%}")
    parts.append(f"{_duration(elapsed)} ETA {_duration(eta)}")
    return "  ".join(parts)
