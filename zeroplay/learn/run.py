"""A self-play run in a folder: self-play, training, gating, checkpoints; resumable.

Files in the run folder (every one written to a temporary name, then renamed; NNNN is the
iteration that wrote it):

* ``config.toml``: the run configuration (``RunConfig``)
* ``gen_NNNN.pt``: the network of each generation (the one that plays)
* ``optimizer_NNNN.pt``: optimiser state, so a resumed run trains on seamlessly
* ``trained_NNNN.pt``: with weight averaging (``training.weight_average``), the trained
  weights, which training goes on from (the generation holds their average)
* ``samples/NNNN.npz``: each iteration's self-play samples (``zeroplay.learn.replay``)
* ``samples/reanalysis_NNNN.npz``: with reanalysis (``training.reanalyse_positions``), the
  new targets iteration NNNN gave rows of the window (``zeroplay.learn.reanalyse``)
* ``metrics.jsonl``: one JSON object per iteration
* ``state.json``: written last in each iteration, the commit point: it names the
  optimiser file (and the trained weights' file), the iterations in the replay window and
  the best generation, and a resumed run reads only what it names (a newer file, from an
  iteration that never committed, is ignored and overwritten)
* ``best.pt``: a copy of the best generation, refreshed after the commit (and on resume)
* ``config_changes.jsonl``: the settings changed on resume with ``--override-config``, each
  with the iteration it was resumed at

The lock, durable writes, commit and test hooks are ``zeroplay.learn.runfolder``'s, shared with
``zeroplay pg``'s run folders. The test hooks' points here: reanalysis, selfplay, training,
gating, and saving:checkpoint / trained / optimizer / samples / metrics / state / best /
cleanup (and "saving", between the optimiser and the samples).
"""

from __future__ import annotations

import io
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from zeroplay.evaluate.mistakes import load_positions, raw_network_mistake_rate
from zeroplay.games import Game, get_game
from zeroplay.learn import runfolder
from zeroplay.learn.actors import ActorBackend, ActorSettings, actor_summary, merge_deliveries
from zeroplay.learn.averaging import WeightAverage
from zeroplay.learn.backends import make_actors
from zeroplay.learn.config import (
    GatingConfig,
    RunConfig,
    TrainingConfig,
    default_config,
    from_toml,
    to_toml,
    validate,
)
from zeroplay.learn.reanalyse import search_targets
from zeroplay.learn.replay import Reanalysis, ReplayBuffer
from zeroplay.learn.restarts import misjudged_states
from zeroplay.learn.runfolder import CRASH_AT_ENV as CRASH_AT_ENV  # re-exported for the tests
from zeroplay.learn.runfolder import INTERRUPT_AT_ENV as INTERRUPT_AT_ENV
from zeroplay.learn.runfolder import RunFolderError
from zeroplay.learn.runfolder import folder_lock as folder_lock  # re-exported for the commands
from zeroplay.learn.training import held_out_losses, make_optimizer, schedule_iteration, train
from zeroplay.net.checkpoint import load_checkpoint, save_checkpoint
from zeroplay.net.network import NetworkEvaluator, PolicyValueNet, compute_dtype
from zeroplay.play.agents import SearchAgent, make_agent
from zeroplay.play.arena import MatchResult, play_match
from zeroplay.search.config import SearchConfig
from zeroplay.util.errors import UserError
from zeroplay.util.files import atomic_write_bytes

# The random streams that draw an iteration's restart states and its reanalysed positions
# (their own, beside the seed's).
RESTART_STREAM = 7
REANALYSE_STREAM = 11


class RunError(RunFolderError):
    """A run folder that cannot be started or resumed (reported in one line)."""


def gating_agent(game: Game, net: PolicyValueNet, simulations: int, seed: int,
                 precision: str = "auto", search: str = "puct",
                 max_considered_actions: int = 16) -> SearchAgent:
    config = SearchConfig(simulations=simulations, search=search,
                          max_considered_actions=max_considered_actions)
    return SearchAgent(game, NetworkEvaluator(net, precision=precision), config, seed,
                       name="network")


def promotes(result: MatchResult | None, gate: GatingConfig) -> bool:
    """Whether the new network becomes the best: always with ``always_promote``, else when
    its gating score reaches the threshold."""
    return gate.always_promote or (result is not None and result.score >= gate.threshold)


def chained_elo(elo: dict, iteration: int, best_generation: int,
                result: MatchResult | None) -> float | None:
    """The new generation's Elo on the gating chain: the best's plus the match's difference
    (None without a gating match)."""
    if result is None:
        return None
    return elo[str(best_generation)] + result.chain_elo


def make_buffer(cfg: TrainingConfig) -> ReplayBuffer:
    return ReplayBuffer(cfg.window_min_positions, cfg.window_exponent, cfg.window_scale,
                        cfg.window_generations, cfg.held_out_every)


class Run:
    def _search_mode(self) -> dict:
        """Gating and evaluation agents search as self-play does (PUCT or Gumbel)."""
        sp = self.config.selfplay
        return {"search": sp.search, "max_considered_actions": sp.max_considered_actions}

    def __init__(self, folder: Path, config: RunConfig, device: torch.device, quiet: bool,
                 precision: str = "auto", actors: ActorSettings | None = None):
        self.folder = Path(folder)
        self.config = config
        self.game = get_game(config.game)
        self.device = device
        self.precision = precision  # for the network's inference and training passes
        self.dtype = compute_dtype(device, precision)
        self.quiet = quiet
        self.state = {"iteration": 0, "best_generation": 0, "training_step": 0,
                      "elo": {"0": 0.0}, "optimizer": None, "trained": None,
                      "wall_seconds": 0.0}
        self.metrics: list[dict] = []
        self._target: int | None = None  # the iteration run() goes to, for progress bars
        self._positions = None  # the labelled positions of the ground truth, once loaded
        self.buffer = make_buffer(config.training)
        # Built now so that a bad opponent spec fails before any training.
        opponent = config.evaluation.opponent
        self.reference = make_agent(opponent, self.game, seed=1) if opponent else None
        self.actor_settings = actors or ActorSettings()
        # started with the first iteration (zeroplay.learn.backends.make_actors)
        self._actors: ActorBackend | None = None
        self._ordered: set[int] = set()  # iterations whose games these actors were given
        self.clock = runfolder.RunClock()  # the run's wall time, over all its sessions

    # ---- starting and resuming ----------------------------------------------------------
    @classmethod
    def open(cls, folder: Path, game: str, config: RunConfig | None, device: torch.device,
             quiet: bool = False, init: Path | None = None, precision: str = "auto",
             actors: ActorSettings | None = None, override_config: bool = False) -> Run:
        """Resume the run in ``folder``, or start one there with ``config`` (default: the
        game's), from the weights of the checkpoint ``init`` when given, whose architecture
        then replaces the configured. A resumed run keeps its recorded configuration: a
        ``config`` that differs from it is refused, or with ``override_config`` applied and
        recorded (``zeroplay.learn.runfolder.check_resumed_config``). ``actors`` says where
        self-play runs (default: in this process); ``close`` stops them."""
        folder = Path(folder)
        recorded = runfolder.recorded_config(folder, RunError)
        if recorded is not None:
            stored = from_toml(recorded, game)
            if config is not None:
                if init is not None:  # the run's network came from it, not from config
                    config = replace(config, network=stored.network)
                stored = runfolder.check_resumed_config(folder, stored, validate(config),
                                                        override_config, to_toml,
                                                        error=RunError)
            run = cls(folder, stored, device, quiet, precision, actors)
            run._resume()
            return run
        if config is None:
            config = default_config(game)
        start_net = None
        if init is not None:
            start_net, _ = load_checkpoint(init, get_game(game))
            config = replace(config, network=start_net.config)
        # Everything that can refuse the run does so before the folder exists.
        run = cls(folder, validate(config), device, quiet, precision, actors)
        folder.mkdir(parents=True, exist_ok=True)
        if start_net is not None:
            save_checkpoint(run._checkpoint(0), start_net, 0, 0, extra={"init": str(init)})
            run._publish_best(0)
        runfolder.write_text(folder / runfolder.CONFIG_FILE, to_toml(config))
        return run

    def _resume(self) -> None:
        """Read what ``state.json`` commits to, and nothing newer."""
        stored = runfolder.read_state(self.folder)
        if stored is None:
            return  # interrupted before the first iteration finished: start afresh
        # A run from before versioned files: one optimizer.pt, no wall time.
        self.state = {**self.state, "optimizer": "optimizer.pt", **stored}
        self.clock.resume(self.state["wall_seconds"])
        # Training on with a fresh optimiser would silently be another run.
        if self.state["optimizer"]:
            runfolder.require_file(self.folder, self.state["optimizer"], "the optimiser state",
                                   RunError)
        if self.state.get("trained"):
            runfolder.require_file(self.folder, self.state["trained"], "the trained weights",
                                   RunError)
        done = self.state["iteration"]
        self.metrics = runfolder.read_jsonl(self.folder / runfolder.METRICS_FILE, up_to=done)
        if "replay" in self.state:
            self.buffer.load(self.folder, self.state["replay"])
        elif (self.folder / "replay.npz").exists():
            self.buffer.load_legacy(self.folder / "replay.npz")
        self._after_commit()  # a crash after the last commit may have left these undone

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
        """Copy a generation's checkpoint to ``best.pt`` (atomically, like every file here),
        unless it already is that copy."""
        runfolder.copy_file(self._checkpoint(generation), self.folder / "best.pt")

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

    # ---- one iteration, in phases ---------------------------------------------------------
    def step(self) -> dict:
        cfg = self.config
        iteration = self.iteration + 1
        seed = cfg.seed * 1_000_003 + iteration
        rng = np.random.default_rng(seed)
        latest, best = self._latest_and_best()
        started = time.perf_counter()
        # Before the games are collected: remote actors play them meanwhile.
        reanalysis = self._reanalyse(latest, iteration)
        samples, play_stats, actors = self._self_play(iteration, seed)
        self.buffer.add(iteration, samples)
        # With weight averaging the new generation (the average) is not what trains on.
        schedule_at = self._schedule_at(iteration)
        latest, trained, optimizer, train_stats, train_seconds = self._train(
            latest, iteration, schedule_at, rng)
        arena_start = time.perf_counter()
        gating = self._gate(latest, best, iteration, seed)
        evaluation = self._evaluate(latest, iteration)
        arena_seconds = time.perf_counter() - arena_start
        ground_truth = self._ground_truth(latest, iteration)
        held_out = self._held_out_losses(latest)
        promoted = promotes(gating, cfg.gating)
        elo = dict(self.state["elo"])
        new_elo = chained_elo(elo, iteration, self.state["best_generation"], gating)
        if new_elo is not None:
            elo[str(iteration)] = new_elo
        step = self.state["training_step"] + train_stats.steps
        seconds = time.perf_counter() - started
        play_seconds = seconds if actors else play_stats.seconds
        ev = cfg.evaluation
        record = {
            "iteration": iteration,
            "generation": iteration,
            "best_generation": iteration if promoted else self.state["best_generation"],
            "promoted": promoted,
            "policy_loss": train_stats.policy_loss,
            "value_loss": train_stats.value_loss,
            "value_loss_by_stage": train_stats.value_loss_by_stage,
            **({"moves_left_loss": train_stats.moves_left_loss}
               if train_stats.moves_left_loss is not None else {}),
            "held_out": held_out,
            "policy_entropy": train_stats.policy_entropy,
            "target_entropy": train_stats.target_entropy,
            "learning_rate": train_stats.learning_rate,
            **({"schedule_iteration": schedule_at} if cfg.budget_minutes else {}),
            "training_steps": step,
            "samples_seen": step * cfg.training.batch_size,
            "buffer_size": len(self.buffer),
            "buffer_window": self.buffer.window(),
            # With remote actors, selfplay.seconds is the learner's wait for games, and the
            # rates are over the whole iteration (the actors play on while it trains).
            "selfplay": {**asdict(play_stats),
                         "games_per_second": play_stats.games / play_seconds,
                         "positions_per_second": play_stats.positions / play_seconds},
            "arena": gating and gating.as_dict(),
            "evaluation": evaluation and {"opponent": ev.opponent,
                                          "simulations": ev.simulations,
                                          **evaluation.as_dict()},
            "ground_truth": ground_truth,
            **({"reanalysis": reanalysis} if reanalysis else {}),
            "actors": actors and {
                **actors,
                # Over the iteration: new positions against positions drawn for training
                # (their ratio: how often each position is trained on).
                "produced_per_second": len(samples) / seconds,
                "consumed_per_second": train_stats.steps * cfg.training.batch_size / seconds,
            },
            "elo": new_elo,
            "seconds": {"selfplay": play_stats.seconds, "training": train_seconds,
                        "arena": arena_seconds, "total": seconds},
            # The run's own time so far, up to this commit (resumes add up, loading and
            # commits included; time stopped is not counted): the x axis of strength
            # against minutes.
            "wall_seconds": self.clock.seconds(),
        }
        with runfolder.interrupts_deferred():
            self._commit(record, latest, trained, optimizer, elo)
        return record

    def _self_play(self, iteration: int, seed: int):
        """The iteration's games from the actors and, for remote actors, what each delivered
        and any replaced. Iteration k's games are played with the best network after
        iteration k - 1 - lag: in-process (lag 0) the newest; remote actors (lag 1) are
        given iteration k + 1's games now, so they play them while the learner trains
        this one, with a network the learner already has. Either way the games depend on
        the seed alone, not on the actors' timing."""
        runfolder.reached("selfplay", iteration)
        actors = self.actors()
        ahead = [iteration, iteration + 1] if actors.remote else [iteration]
        for planned in ahead:
            if planned in self._ordered:
                continue
            if self._target is None or planned <= self._target or planned == iteration:
                # the newest iteration committed when these games are first ordered
                source = planned - 1 - actors.lag
                generation = self._best_after(source)
                actors.plan(planned, generation, self._checkpoint(generation),
                            self._restart_states(planned, source, generation))
                self._ordered.add(planned)
        started = time.perf_counter()
        games = self.config.selfplay.games_per_iteration
        with self._bar(games, f"{self._label(iteration)} self-play") as bar:
            deliveries = actors.collect(iteration, seed, on_game_end=lambda: bar.update(1))
        samples, stats = merge_deliveries(self.game, deliveries,
                                          time.perf_counter() - started)
        if not actors.remote:
            return samples, stats, None
        # Each lost actor has been reported on stderr, in one line, as it happened.
        events = [event.as_dict() for event in actors.take_events()]
        return samples, stats, {"count": self.actor_settings.workers or None,
                                "per_actor": actor_summary(deliveries, iteration),
                                "events": events}

    def _restart_states(self, planned: int, source: int, generation: int
                        ) -> np.ndarray | None:
        """The states that ``selfplay.restart_fraction`` of iteration ``planned``'s games
        start from: positions of iteration ``source``'s games (those trained on), drawn by
        the value error of ``generation``, the network that plays them (None: no restarts;
        always so in the first iteration)."""
        cfg = self.config
        count = round(cfg.selfplay.restart_fraction * cfg.selfplay.games_per_iteration)
        part = next((p for p in self.buffer.parts if p.iteration == source), None)
        if not count or part is None:
            return None
        net, _ = load_checkpoint(self._checkpoint(generation), self.game, self.device)
        rng = np.random.default_rng([cfg.seed, planned, RESTART_STREAM])
        states = misjudged_states(net, part.train, cfg.training, count, rng, self.dtype)
        return states if len(states) else None

    def _reanalyse(self, net: PolicyValueNet, iteration: int) -> dict | None:
        """Search ``training.reanalyse_positions`` positions of the window again with ``net``
        (the newest generation) and give them the new targets (None: no reanalysis)."""
        count = self.config.training.reanalyse_positions
        if not count or not self.buffer.parts:
            return None
        runfolder.reached("reanalysis", iteration)
        started = time.perf_counter()
        rng = np.random.default_rng([self.config.seed, iteration, REANALYSE_STREAM])
        source, rows, states = self.buffer.draw_for_reanalysis(count, rng)
        evaluator = NetworkEvaluator(net, self.device, self.precision)
        policy, search_value = search_targets(self.game, evaluator, self.config.selfplay,
                                              states, int(rng.integers(2**31)))
        self.buffer.reanalysed(iteration, Reanalysis(source=source, rows=rows, policy=policy,
                                                     search_value=search_value))
        return {"positions": len(rows), "seconds": time.perf_counter() - started}

    def _best_after(self, iteration: int) -> int:
        """The best generation once ``iteration`` had committed (0 before the first)."""
        if iteration >= self.iteration:
            return self.state["best_generation"]
        for record in self.metrics:
            if record["iteration"] == iteration:
                return record["best_generation"]
        return 0

    def actors(self) -> ActorBackend:
        """The self-play actors, started on first use."""
        if self._actors is None:
            self._ordered = set()
            self._actors = make_actors(self.actor_settings, self.config.game,
                                       self.config.selfplay, self.device, self.precision,
                                       self.config.seed)
        return self._actors

    def close(self) -> None:
        """Stop the actors (remote ones drop the batches they are playing)."""
        if self._actors is not None:
            self._actors.close()
            self._actors = None

    def _schedule_at(self, iteration: int) -> float:
        """The learning-rate schedule's position for ``iteration`` (``schedule_iteration``):
        the iteration itself unless a time budget is spent faster."""
        cfg = self.config
        return schedule_iteration(iteration, cfg.training.cosine_iterations or cfg.iterations,
                                  self.clock.seconds(), cfg.budget_minutes)

    def _train(self, latest: PolicyValueNet, iteration: int, schedule_at: float,
               rng: np.random.Generator):
        """Training continues from the trained weights committed last (the latest network
        itself without weight averaging), with the optimiser state committed with them.
        ``schedule_at`` is the learning-rate schedule's position (``_schedule_at``).
        Returns the new generation's network (the average, with weight averaging), the
        trained one (the same network without), the optimiser, the statistics and the
        seconds."""
        cfg = self.config.training
        trained = latest
        if self.state.get("trained"):
            trained, _ = load_checkpoint(self.folder / self.state["trained"], self.game,
                                         self.device)
        optimizer = make_optimizer(trained, cfg)
        if self.state["optimizer"] and (self.folder / self.state["optimizer"]).exists():
            optimizer.load_state_dict(torch.load(self.folder / self.state["optimizer"],
                                                 map_location=self.device, weights_only=True))
        average = (WeightAverage(latest, cfg.weight_average, self.state["training_step"])
                   if cfg.weight_average else None)
        started = time.perf_counter()
        runfolder.reached("training", iteration)
        with self._bar(cfg.steps_per_iteration, f"{self._label(iteration)} training") as bar:
            def after_step() -> None:
                if average is not None:
                    average.update(trained)
                bar.update(1)

            stats = train(trained, optimizer, self.game, self.buffer.training, cfg, schedule_at,
                          rng, on_step=after_step, dtype=self.dtype)
        generation = average.network if average is not None else trained
        return generation, trained, optimizer, stats, time.perf_counter() - started

    def _gate(self, latest: PolicyValueNet, best: PolicyValueNet, iteration: int,
              seed: int) -> MatchResult | None:
        """The new network against the best (None when gating plays no games)."""
        runfolder.reached("gating", iteration)
        gate = self.config.gating
        if gate.games == 0:
            return None
        with self._bar(gate.games, f"{self._label(iteration)} arena") as bar:
            return play_match(
                self.game,
                gating_agent(self.game, latest, gate.simulations, seed, self.precision,
                             **self._search_mode()),
                gating_agent(self.game, best, gate.simulations, seed + 1, self.precision,
                             **self._search_mode()),
                gate.games, opening_plies=gate.opening_moves, seed=seed,
                on_game_end=lambda: bar.update(1),
            )

    def _evaluate(self, latest: PolicyValueNet, iteration: int) -> MatchResult | None:
        """A match against the fixed opponent, when due: the same openings every time, so
        the scores compare across generations."""
        ev = self.config.evaluation
        if self.reference is None or ev.games == 0 or iteration % ev.every:
            return None
        with self._bar(ev.games, f"{self._label(iteration)} vs {ev.opponent}") as bar:
            return play_match(
                self.game,
                gating_agent(self.game, latest, ev.simulations, self.config.seed,
                             self.precision, **self._search_mode()),
                self.reference, ev.games, opening_plies=self.config.gating.opening_moves,
                seed=self.config.seed, on_game_end=lambda: bar.update(1),
            )

    def _held_out_losses(self, net: PolicyValueNet) -> dict | None:
        held = self.buffer.held_out
        if held is None:
            return None
        return {**held_out_losses(net, held, self.config.training, self.dtype),
                "positions": len(held)}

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

    # ---- the commit ---------------------------------------------------------------------
    def _commit(self, record: dict, latest: PolicyValueNet, trained: PolicyValueNet,
                optimizer, elo: dict) -> None:
        """Write the iteration's own files, then ``state.json`` naming them: the commit. A
        crash before it leaves the last committed iteration as it was; after it, the
        resumed run redoes what follows (``_after_commit``)."""
        iteration = record["iteration"]
        runfolder.reached("saving:checkpoint", iteration)
        save_checkpoint(self._checkpoint(iteration), latest, iteration,
                        record["training_steps"], extra={"elo": record["elo"]})
        trained_name = None
        if trained is not latest:
            runfolder.reached("saving:trained", iteration)
            trained_name = f"trained_{iteration:04d}.pt"
            save_checkpoint(self.folder / trained_name, trained, iteration,
                            record["training_steps"])
        runfolder.reached("saving:optimizer", iteration)
        optimizer_name = f"optimizer_{iteration:04d}.pt"
        optimizer_bytes = io.BytesIO()
        torch.save(optimizer.state_dict(), optimizer_bytes)
        atomic_write_bytes(self.folder / optimizer_name,
                           lambda handle: handle.write(optimizer_bytes.getvalue()))
        runfolder.reached("saving", iteration)  # the SIGINT test's mid-save point
        runfolder.reached("saving:samples", iteration)
        self.buffer.save(self.folder)
        runfolder.reached("saving:metrics", iteration)
        metrics = [*self.metrics, record]
        runfolder.write_jsonl(self.folder / runfolder.METRICS_FILE, metrics)
        runfolder.reached("saving:state", iteration)
        state = {"iteration": iteration, "best_generation": record["best_generation"],
                 "training_step": record["training_steps"], "elo": elo,
                 "optimizer": optimizer_name, "trained": trained_name,
                 "replay": self.buffer.state(),
                 "wall_seconds": record["wall_seconds"]}
        runfolder.commit(self.folder, state)
        self.state, self.metrics = state, metrics
        runfolder.reached("saving:best", iteration)
        self._after_commit()

    def _after_commit(self) -> None:
        """What follows from the committed state: ``best.pt`` the best generation's copy, and
        no file the state no longer needs (older optimisers, evicted samples, the
        pre-versioning ``optimizer.pt`` and ``replay.npz``, temporary files)."""
        self._publish_best(self.state["best_generation"])
        runfolder.reached("saving:cleanup", self.iteration)
        runfolder.remove_files_not_named(self.folder, ("optimizer*.pt", "trained_*.pt"),
                                         {self.state["optimizer"], self.state.get("trained")})
        if "replay" in self.state:
            self.buffer.remove_stale_files(self.folder)
            legacy = self.folder / "replay.npz"
            if legacy.exists():
                legacy.unlink()
        runfolder.remove_temporary_files(self.folder)

    def out_of_time(self) -> bool:
        """Whether the run's time budget (``budget_minutes``) is spent; never without one."""
        budget = self.config.budget_minutes
        return bool(budget) and self.clock.seconds() >= 60.0 * budget

    def run(self, iterations: int) -> None:
        """Iterate until the run has ``iterations`` or its time budget is spent, one summary
        line after each."""
        started, first = time.perf_counter(), self.iteration
        self._target = iterations
        while self.iteration < iterations and not self.out_of_time():
            record = self.step()
            elapsed = time.perf_counter() - started
            eta = elapsed / (self.iteration - first) * (iterations - self.iteration)
            if self.config.budget_minutes:
                eta = min(eta, max(0.0, 60.0 * self.config.budget_minutes
                                   - self.clock.seconds()))
            self._log(summary_line(record, iterations, elapsed, eta))


def summary_line(record: dict, target: int, elapsed: float, eta: float) -> str:
    """One iteration in under 120 characters: progress, data, losses, gating, strength,
    time."""
    play, arena = record["selfplay"], record["arena"]
    parts = [
        f"iter {record['iteration']}/{target}",
        f"{play['positions_per_second']:.0f} pos/s",
        f"loss {record['policy_loss']:.3f}/{record['value_loss']:.3f}",  # policy/value
    ]
    if arena:
        parts.append(f"arena {arena['wins']}-{arena['draws']}-{arena['losses']} "
                     + ("promoted" if record["promoted"]
                        else f"kept {record['best_generation']}"))
    evaluation = record.get("evaluation")
    if evaluation:
        parts.append(f"vs {evaluation['opponent']} {evaluation['score']:.2f}")
    actors = record.get("actors")
    if actors:  # positions made and drawn for training, a second; replacements
        parts.append(f"made/used {actors['produced_per_second']:.0f}/"
                     f"{actors['consumed_per_second']:.0f} a s")
        if actors["events"]:
            parts.append(f"replaced {len(actors['events'])}")
    truth = record.get("ground_truth")
    if truth:
        parts.append(f"optimal {1 - truth['mistake_rate']:.1%}")
    parts.append(f"{runfolder.duration(elapsed)} ETA {runfolder.duration(eta)}")
    return "  ".join(parts)
