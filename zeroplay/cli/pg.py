"""``zeroplay pg``: train by a policy-gradient method (a board game's run folder, or
CartPole)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from zeroplay.util.errors import UserError


def _terminate(signum, frame):  # SIGTERM ends a run like Ctrl-C does
    raise KeyboardInterrupt


def settings_from_args(args: argparse.Namespace) -> dict:
    """The settings a new run takes from the command line (TOML-shaped)."""
    from zeroplay.pg.config import load_config_file, parse_assignment

    settings: dict = load_config_file(Path(args.config)) if args.config else {}
    settings.pop("algo", None)
    settings.pop("game", None)
    assignments = [parse_assignment(text) for text in args.set or []]
    if args.baseline is not None:
        assignments.append({"update": {"baseline": args.baseline}})
    if args.seed is not None:
        assignments.append({"seed": args.seed})
    for assignment in assignments:
        for key, value in assignment.items():
            if isinstance(value, dict):
                settings.setdefault(key, {}).update(value)
            else:
                settings[key] = value
    return settings


def run(args: argparse.Namespace) -> int:
    import torch

    torch.set_num_threads(args.threads)
    if args.env:
        from zeroplay.pg.cartpole import run_cartpole_command

        return run_cartpole_command(args, settings_from_args(args))
    if not args.game:
        raise UserError("name a board game (--game) or an environment (--env cartpole)")
    if not args.run:
        raise UserError("--game needs --run DIR, the run folder")
    from zeroplay.learn.runfolder import folder_lock
    from zeroplay.pg.run import PGRun

    folder = Path(args.run)
    settings = settings_from_args(args)
    if args.override_config and not settings:
        raise UserError("--override-config needs the settings to apply (--config, --set, "
                        "--seed or --baseline)")
    # Held before anything is read or written (a new run's folder is made for it), so that
    # two commands never both write one folder.
    with folder_lock(folder, "pg"):
        session = PGRun.open(folder, args.algo, args.game, settings, quiet=args.quiet,
                             override_config=args.override_config)
        return _train(session, args, folder)


def _train(session, args: argparse.Namespace, folder: Path) -> int:
    from zeroplay.learn.runfolder import target_iteration

    target = target_iteration(args.iterations, session.target, session.iteration, folder)
    if session.config.algo == "alphago":  # its stages fix its length (PGRun.run)
        target = min(target, session.target)
    if target == session.iteration:
        print(f"{folder} holds a run already at iteration {target}: nothing to do (pass "
              f"--iterations N with N > {target} to train on)")
        return 0
    if not args.quiet:
        verb = "resuming" if session.iteration else "starting"
        limit = f", or {args.minutes:g} minutes" if args.minutes else ""
        print(f"{verb} {session.config.algo} run on {session.config.game} in {folder} at "
              f"iteration {session.iteration + 1}, until iteration {target}{limit}",
              flush=True)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        session.run(args.iterations, args.minutes)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {folder} holds a consistent run at its last save "
              f"(iteration {session.saved_iteration}); run the same "
              "command to resume", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"done at iteration {session.iteration}: best network {folder / 'best.pt'} "
              f"(iteration {session.state['best_iteration']})")
    return 0
