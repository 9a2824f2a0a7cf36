"""The ``zeroplay`` command line. Subcommands import their heavy modules lazily, so that
``zeroplay --help`` answers without loading numba or torch."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from zeroplay import __version__

GAME_NAMES = ("tictactoe", "connect4")  # checked against games.GAMES by the tests


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2, as argparse does)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_game(parser: argparse.ArgumentParser, required: bool = True) -> None:
    parser.add_argument(
        "--game", choices=GAME_NAMES, required=required, help="which game: %(choices)s"
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="zeroplay",
        description="AlphaZero-style self-play engine for small board games.",
        epilog="Run 'zeroplay COMMAND --help' for the options of one command.",
    )
    parser.add_argument("--version", action="version", version=f"zeroplay {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    analyze = commands.add_parser(
        "analyze",
        help="read positions (move sequences) on stdin, write one JSON line each",
        description=(
            "Read positions from standard input, one move sequence per line (e.g. 4453 in "
            "Connect Four; an empty line is the empty board), and write one JSON object per "
            "line with the legal moves, the result and the agent's choice. A bad line gives "
            "an object with an 'error' field; the command goes on with the next line."
        ),
    )
    _add_game(analyze)
    analyze.add_argument(
        "--agent", default="random", help="who picks 'best' (default: %(default)s)"
    )
    analyze.add_argument("--seed", type=int, default=None, help="random seed (reproducible)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        if args.command == "analyze":
            from zeroplay.commands.analyze import run

            return run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
