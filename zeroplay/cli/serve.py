"""``zeroplay serve``: the browser board (``zeroplay.web``) on a local address."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from zeroplay.util.errors import UserError

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def run(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from zeroplay.web.app import create_app
        from zeroplay.web.engine import Limits
    except ImportError as error:
        raise UserError(f"zeroplay serve needs the web extra ({error.name} is missing): "
                        "pip install -e '.[web]'") from None
    runs = None if args.runs is None else Path(args.runs)
    if runs is not None and not runs.is_dir():
        raise UserError(f"--runs {runs}: no such folder")
    if args.agent is not None:  # a bad --agent is the operator's mistake: say so now
        from zeroplay.games import get_game
        from zeroplay.play.agents import make_agent

        make_agent(args.agent, get_game(args.game or "connect4"), simulations=1)
    limits = Limits(max_simulations=args.max_sims, max_seconds=args.max_seconds)
    app = create_app(game=args.game, agent=args.agent, runs=runs, limits=limits)
    shown = f"[{args.host}]" if ":" in args.host else args.host
    print(f"zeroplay serve: open http://{shown}:{args.port}/ (Ctrl-C stops)", flush=True)
    if args.host not in LOCAL_HOSTS:
        print(f"zeroplay serve: warning: listening on {args.host}, reachable from other "
              "machines; anyone who can reach it can run searches here", file=sys.stderr)
    try:
        uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    finally:
        app.state.pool.shutdown(wait=False, cancel_futures=True)
    return 0
