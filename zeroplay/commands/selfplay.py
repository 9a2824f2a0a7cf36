"""``zeroplay selfplay``: start or resume a training run."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from zeroplay.network import pick_device
from zeroplay.run import Run
from zeroplay.runconfig import default_config, load_config_file


def _terminate(signum, frame):  # SIGTERM ends a run like Ctrl-C does
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    folder = Path(args.run)
    config = load_config_file(Path(args.config), args.game) if args.config else (
        default_config(args.game)
    )
    device = pick_device(args.device)
    init = Path(args.init) if args.init else None
    session = Run.open(folder, args.game, config, device, quiet=args.quiet, init=init,
                       precision=args.precision)
    if init is not None and session.iteration > 0:
        print(f"note: {folder} already holds a run; --init is ignored", file=sys.stderr)
    target = args.iterations or session.config.iterations
    if not args.quiet:
        verb = "resuming" if session.iteration else "starting"
        print(f"{verb} {session.config.game} run in {folder} at iteration "
              f"{session.iteration + 1}, until iteration {target} (device {device}, "
              f"{str(session.dtype).removeprefix('torch.')})",
              flush=True)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        session.run(target)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {folder} holds a consistent run at iteration "
              f"{session.iteration}; run the same command to resume", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"done: best network {folder / 'best.pt'} (generation "
              f"{session.state['best_generation']})")
    return 0
