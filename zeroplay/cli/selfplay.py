"""``zeroplay selfplay``: start or resume a training run."""

from __future__ import annotations

import argparse
import signal
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from zeroplay.learn import runfolder
from zeroplay.learn.actors import ActorSettings
from zeroplay.learn.config import (
    RunConfig,
    default_config,
    from_toml,
    load_config_file,
    validate,
)
from zeroplay.learn.run import Run
from zeroplay.learn.runfolder import folder_lock, target_iteration
from zeroplay.learn.settings_file import ConfigError
from zeroplay.net.checkpoint import resolve_checkpoint
from zeroplay.net.network import pick_device
from zeroplay.play.arena import plural
from zeroplay.util.errors import UserError
from zeroplay.util.threads import torch_threads, usable_cores

if TYPE_CHECKING:
    import torch


def _terminate(signum, frame):  # SIGTERM ends a run like Ctrl-C does
    raise KeyboardInterrupt


def actor_settings(args: argparse.Namespace) -> ActorSettings:
    """Where self-play runs, from the command line (refusing what cannot work)."""
    if not all(0 <= amount < float("inf") for amount in (args.actor_cpus, args.actor_gpus)):
        raise UserError("--actor-cpus and --actor-gpus take a number of at least 0")
    if not 0 <= args.actor_timeout < float("inf"):
        raise UserError("--actor-timeout takes a number of seconds, at least 0 (0: automatic)")
    remote = args.workers or args.ray is not None
    if args.actor_timeout and not remote:
        raise UserError("--actor-timeout needs --workers or --ray")
    for flag in ("actor_games", "actor_cpus", "actor_gpus"):
        default = {"actor_games": None, "actor_cpus": 1.0, "actor_gpus": 0.0}[flag]
        if getattr(args, flag) != default and not remote:
            raise UserError(f"--{flag.replace('_', '-')} needs --workers or --ray")
    if args.ray is None and (args.actor_cpus != 1.0 or args.actor_gpus != 0.0):
        raise UserError("--actor-cpus and --actor-gpus are for Ray actors (--ray)")
    if args.ray is not None:  # now, before the run folder is made, not at the first iteration
        try:
            import ray  # noqa: F401
        except ImportError:
            from zeroplay.learn.ray_actors import INSTALL_HINT

            raise UserError(INSTALL_HINT) from None
    device = args.actor_device or ("cuda" if args.actor_gpus > 0 else "cpu")
    if device != "cpu" and not remote:
        raise UserError("--actor-device needs --workers or --ray (without them, --device "
                        "is the one device)")
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available() and args.ray is None:
            raise UserError(f"--actor-device {device}: this machine has no CUDA GPU")
    elif device != "cpu":
        raise UserError(f"--actor-device {device!r}: use cpu, cuda or cuda:N")
    return ActorSettings(workers=args.workers, ray=args.ray, device=device,
                         games=args.actor_games or 0, threads=args.actor_threads,
                         cpus=args.actor_cpus, gpus=args.actor_gpus,
                         timeout=args.actor_timeout)


def share_cores(actors: ActorSettings) -> None:
    """Leave the cores that actors on this machine use to them: a learner with one torch
    thread a usable core besides would oversubscribe them (each process then runs several
    times slower). ZEROPLAY_THREADS or an explicit OMP_NUM_THREADS wins; actors on a
    cluster are not counted."""
    local = actors.ray is None or actors.ray == ""
    if not actors.remote or not local:
        return
    cores = usable_cores()
    busy = (actors.workers or max(1, cores - 1)) * actors.threads  # --ray's default count
    threads = torch_threads(reserved=busy, cores=cores)
    if threads is not None:
        import torch

        torch.set_num_threads(threads)


def precision_note(device: torch.device, dtype: torch.dtype, precision: str) -> str | None:
    """A note for a CPU that the automatic choice left in float32 (no AMX), where the network
    bounds training's speed (the recipes are sized for such a CPU)."""
    import torch

    if device.type == "cpu" and precision == "auto" and dtype == torch.float32:
        return ("note: this CPU has no AMX, so the network runs in float32 and bounds the "
                "run's speed (with AMX, bfloat16 self-play measured 1.8-2.5x faster: "
                "docs/GUIDE.md, 'Precision')")
    return None


def actors_phrase(actors: ActorSettings) -> str:
    """Where self-play runs, as the start line's tail ("; self-play on 2 actor processes
    (device cpu)"); empty in-process."""
    if actors.ray is not None:
        count = (plural(actors.workers, "Ray actor") if actors.workers
                 else "one Ray actor per CPU")
        return f"; self-play on {count} ({actors.ray or 'a local Ray'}, device {actors.device})"
    if actors.workers:
        return (f"; self-play on {plural(actors.workers, 'actor process', 'actor processes')}"
                f" (device {actors.device})")
    return ""


def run(args: argparse.Namespace) -> int:
    folder = Path(args.run)
    # None without --config: a new run takes the game's defaults, a resumed one its own.
    config = load_config_file(Path(args.config), args.game) if args.config else None
    if config is None and args.override_config:
        raise UserError("--override-config needs --config FILE, the configuration to apply")
    if args.budget_minutes is not None:
        config = with_time_budget(folder, args.game, config, args.budget_minutes)
    device = pick_device(args.device)
    # A file, or a shipped network's name (e.g. tictactoe), found before the folder is made.
    init = resolve_checkpoint(args.init) if args.init else None
    actors = actor_settings(args)
    share_cores(actors)
    # Held before anything is read or written (a new run's folder is made for it), so that
    # two commands never both write one folder.
    with folder_lock(folder, "selfplay"):
        session = Run.open(folder, args.game, config, device, quiet=args.quiet, init=init,
                           precision=args.precision, actors=actors,
                           override_config=args.override_config)
        return _train(session, args, folder, init, device, actors)


def with_time_budget(folder: Path, game: str, config: RunConfig | None,
                     minutes: float) -> RunConfig | None:
    """The configuration a command with ``--budget-minutes`` runs: a new run's (``config`` or the
    game's defaults) with that budget. A resumed run keeps its recorded budget, so that its
    schedule stays one run's: another is refused in one line unless ``--config`` brings it
    (then the usual check of a changed configuration applies)."""
    budgeted = replace(config or default_config(game), budget_minutes=minutes)
    try:  # the setting's own range, named by the option the value came from
        validate(budgeted)
    except ConfigError as error:
        raise UserError(f"--budget-minutes {minutes:g}: {error}") from None
    recorded = runfolder.recorded_config(folder)
    if config is None and recorded is not None:
        stored = from_toml(recorded, game).budget_minutes
        if stored != minutes:
            raise UserError(f"{folder} records budget_minutes = {stored:g}; a resumed run "
                            "keeps its budget (to change it, pass --config FILE with "
                            f"budget_minutes = {minutes:g} and --override-config)")
        return None
    return budgeted


def _train(session: Run, args: argparse.Namespace, folder: Path, init: Path | None,
           device, actors: ActorSettings) -> int:
    if init is not None and session.iteration > 0:
        print(f"note: {folder} already holds a run; --init is ignored", file=sys.stderr)
    try:
        target = target_iteration(args.iterations, session.config.iterations,
                                  session.iteration, folder)
    except UserError:
        session.close()
        raise
    if target == session.iteration:
        session.close()
        print(f"{folder} holds a run already at iteration {target}: nothing to do (pass "
              f"--iterations N with N > {target} to train on)")
        return 0
    budget = session.config.budget_minutes
    if session.out_of_time():
        session.close()
        print(f"{folder} has spent its time budget of {budget:g} minutes (at iteration "
              f"{session.iteration}): nothing to do (raise budget_minutes with --config FILE and "
              "--override-config to train on)")
        return 0
    if not args.quiet:
        verb = "resuming" if session.iteration else "starting"
        until = f"until iteration {target}" + (f" or {budget:g} minutes" if budget else "")
        print(f"{verb} {session.config.game} run in {folder} at iteration "
              f"{session.iteration + 1}, {until} (device {device}, "
              f"{str(session.dtype).removeprefix('torch.')})" + actors_phrase(actors), flush=True)
        note = precision_note(device, session.dtype, args.precision)
        if note:
            print(note, file=sys.stderr)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        session.run(target)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {folder} holds a consistent run at iteration "
              f"{session.iteration}; run the same command to resume", file=sys.stderr)
        return 130
    finally:
        session.close()
    if not args.quiet:
        spent = (f"time budget of {budget:g} minutes spent at iteration {session.iteration}; "
                 if session.out_of_time() and session.iteration < target else "")
        print(f"done: {spent}best network {folder / 'best.pt'} (generation "
              f"{session.state['best_generation']})")
    return 0
