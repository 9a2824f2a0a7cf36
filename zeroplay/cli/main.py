"""The ``zeroplay`` command line. Subcommands import their heavy modules lazily, so that
``zeroplay --help`` answers without loading numba or torch."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from zeroplay import __version__
from zeroplay.games.registry import GAME_MODULES as GAME_NAMES
from zeroplay.util.choices import AGENT_HELP, PRECISIONS, SEARCH_MODES
from zeroplay.util.errors import UserError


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
    _add_agent(analyze, "who picks 'best'")

    play = commands.add_parser(
        "play",
        help="play against the engine in the terminal",
        description=(
            "Play a game against an agent in the terminal. Type a move in the game's "
            "notation (the prompt lists the legal ones; help says what a move is), or a board "
            "command: undo, redo, moves, hint, save FILE, load FILE, help (lists them), "
            "quit. The last move is marked, in brackets without colour. "
            "Evaluations run from -1 (lost) to +1 (won) for the side named; +-1.00 marked "
            "'proven' is a result the search proved. After a game you are offered another "
            "from the same start, colours swapped. With input piped in, plays the moves "
            "given (echoing each) and stops at end of input."
        ),
    )
    play.add_argument("--human", action="store_true", help="a human plays one side (default)")
    _add_game(play)
    _add_agent(play, "the engine")
    order = play.add_mutually_exclusive_group()
    order.add_argument("--human-first", dest="human_first", action="store_true", default=True,
                       help="you move first (default)")
    order.add_argument("--human-second", dest="human_first", action="store_false",
                       help="the engine moves first")
    play.add_argument("--position", metavar="MOVES",
                      help="start from the position after these moves (e.g. 4453)")
    play.add_argument("--no-color", action="store_true", help="plain letters, no colours")
    play.add_argument("--device", default=None,
                      help="the torch device of the engine's network: cpu (default), cuda, "
                           "cuda:N")

    arena = commands.add_parser(
        "arena",
        help="play a match between two agents",
        description=(
            "Play a match of A against B. Colours alternate every game; each colour-swapped "
            "pair of games starts from its own random opening. Reports A's wins, draws, "
            "losses, score and the Elo difference with a 95% interval (Wilson's, on the "
            "score, with draws as half a win; a perfect or zero score bounds it from one "
            "side only)."
        ),
    )
    arena.add_argument("agent_a", metavar="A", help=f"first agent: {AGENT_HELP}")
    arena.add_argument("agent_b", metavar="B", nargs="?", default=None,
                       help="second agent, same spellings (default: the shipped checkpoint)")
    _add_game(arena)
    arena.add_argument("--games", type=_positive, default=100, help="games (default 100)")
    arena.add_argument("--opening-moves", type=_non_negative, default=None,
                       help="random moves that open each pair (default: 2, tic-tac-toe 0)")
    _add_sims(arena, per_agent=True)
    arena.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    arena.add_argument("--json", action="store_true", help="print one JSON object")

    bench = commands.add_parser(
        "bench",
        help="measure search speed (and compare with OpenSpiel's C++ MCTS if installed)",
        description=(
            "Measure simulations per second: the tree alone (uniform evaluator, batched), "
            "rollout MCTS, and OpenSpiel's C++ MCTSBot doing the same work in the same run "
            "(pip install 'zeroplay[bench]')."
        ),
    )
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--quick", action="store_true", help="smaller workloads (a smoke run)")
    bench.add_argument("--record", metavar="PATH", default=None,
                       help="append the results as a record to PATH (docs/results/bench.json)")
    bench.add_argument("--label", default=None, help="the record's network name")
    _add_selfplay(commands)
    _add_pg(commands)
    _add_eval(commands)
    _add_report(commands)
    _add_serve(commands)
    return parser


def _add_serve(commands) -> None:
    serve = commands.add_parser(
        "serve", help="play, analyse and watch training in the browser",
        description=(
            "Start a local web server: play any game against an agent by clicking, with the "
            "search's analysis streamed as it thinks (each move's prior, visits and value, "
            "the evaluation bar, the principal variation, the solver's exact scores where "
            "the game has one, and mistakes marked), and the run folders under --runs as "
            "live plots with playable checkpoints. Needs the web extra (pip install -e "
            "'.[web]'). Ctrl-C stops it."
        ),
    )
    _add_game(serve, required=False)
    serve.add_argument("--agent", default=None,
                       help=f"the page's default engine: {AGENT_HELP} (default: the shipped "
                       "network)")
    serve.add_argument("--runs", metavar="DIR", default=None,
                       help="a folder of run folders to list, plot and play")
    serve.add_argument("--host", default="127.0.0.1",
                       help="address to listen on (default 127.0.0.1: this machine only)")
    serve.add_argument("--port", type=_port, default=8000, help="port (default 8000)")
    serve.add_argument("--max-sims", type=_positive, default=20_000, metavar="N",
                       help="the most simulations one request may ask for (default 20000)")
    serve.add_argument("--max-seconds", type=_seconds, default=30.0, metavar="SECONDS",
                       help="the most search time one request may ask for (default 30)")


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return int(text)


EVAL_DESCRIPTION = (
    "Measure AGENT's mistake rate against perfect play: its move in every labelled position, "
    "and how often that move loses the best game-theoretic outcome (win > draw > loss; a "
    "slower win or a faster loss is not a mistake). Positions (--positions FILE to give "
    "others): tic-tac-toe's 4,520 reachable non-terminal positions (exact minimax); Connect "
    "Four: label files in the TSV format of Pascal Pons' test-set labels (default: the set "
    "shipped in zeroplay/data/connect4_positions.tsv); Othello 6x6: 300 late-game positions "
    "(10-16 empty cells) labelled by the endgame solver (zeroplay/data/"
    "othello6_positions.tsv). Two denominators, both reported: 'of all positions' counts "
    "every position, also those where no move can be a mistake (AlphaZero.jl's benchmark); "
    "'of mistake-possible' counts only positions where some legal move loses the outcome "
    "(stricter, higher). Intervals: Wilson 95%. Stages by stones on the board: Connect Four "
    "opening <= 14, middle 15-28, end > 28 (Pons' L1/L2/L3); tic-tac-toe 0-2, 3-5, 6-8; "
    "Othello 6x6 opening <= 12, middle 13-19, end >= 20 (16 empty cells or fewer). With "
    "--play-out, AGENT instead plays each selected won or drawn position to the end against "
    "the 'perfect' agent, and the report says how often it kept the result: won positions "
    "converted, drawn ones held (and the losses); Connect Four ships a set for it, --range "
    "playout."
)


def _add_position_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--positions", nargs="+", metavar="FILE", default=None,
                        help="label files (TSV: moves, score, scores, best_outcome) or "
                        "folders of .tsv files (default: the game's own set)")
    parser.add_argument("--limit", type=_positive, default=None, metavar="N",
                        help="only the first N positions of each file (tic-tac-toe: in order "
                        "of ply)")
    parser.add_argument("--skip", type=_non_negative, default=0, metavar="N",
                        help="leave out the first N positions of each file (before --limit)")
    parser.add_argument("--range", default=None, metavar="NAME",
                        help="a named set of positions the game declares (mistake-possible "
                        "ones but for 'playout'); "
                        "not with --skip or --limit. Connect Four: 'certify' (shipped: 200 "
                        "fresh positions in each of Pons' six categories, which no tuning "
                        "has seen), or, with --positions naming Pons' labels folder, 'tune' "
                        "(his first 200 of each set, which recipes were chosen by) or "
                        "'unseen-pons' (his End-Easy and Begin-Easy positions 201-400); "
                        "for --play-out, 'playout' (shipped: 200 won and 200 drawn positions "
                        "with 8-20 stones, a mistake possible or not, in none of the sets "
                        "above). Othello 6x6: 'certify' (shipped: 600 late-game positions, "
                        "none in the default set)")
    _add_sims(parser)
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")


def _add_eval(commands) -> None:
    evaluate = commands.add_parser(
        "eval", help="mistake rate against perfect play, by game stage",
        description=EVAL_DESCRIPTION,
    )
    evaluate.add_argument("agent", metavar="AGENT", help=f"the agent: {AGENT_HELP}")
    _add_game(evaluate)
    _add_position_options(evaluate)
    evaluate.add_argument("--json", action="store_true", help="print one JSON object")
    play_out = evaluate.add_argument_group(
        "playing on against perfect defence (--play-out)",
        "From the selected won and drawn positions (lost ones are left out), AGENT, the side "
        "to move, plays each game to its end against the 'perfect' agent (--time: its "
        "solver's seconds a move; where the solver runs out of time its fallback, the "
        "shipped network, moves, and those moves are counted and reported, since then the "
        "defence was not perfect). Reported: of won positions, the share converted (won); "
        "of drawn ones, the share held (drawn or won) and the losses; overall and by stage, "
        "with Wilson 95% intervals. --json adds every game's moves (its 'line' replays in "
        "'zeroplay analyze' and the browser).")
    play_out.add_argument("--play-out", action="store_true",
                          help="play on from each position against perfect defence")
    play_out.add_argument("--stones", type=_stone_window, default=None, metavar="LOW-HIGH",
                          help="only positions with LOW to HIGH stones on the board, e.g. "
                          "8-20 (default: any)")
    play_out.add_argument("--per-outcome", type=_positive, default=None, metavar="N",
                          help="at most the first N won and the first N drawn positions "
                          "(after --stones; with several label files, their first, "
                          "then their second, and so on; default 200)")


def _stone_window(text: str) -> tuple[int, int]:
    low, _, high = text.partition("-")
    if not low.isdigit() or not (high or low).isdigit() or int(high or low) < int(low):
        raise argparse.ArgumentTypeError(f"expected LOW-HIGH with whole numbers LOW <= HIGH "
                                         f"(or one number), got {text!r}")
    return int(low), int(high or low)


def _add_report(commands) -> None:
    report = commands.add_parser(
        "report", help="PNG plots of a run folder, pg runs' learning curves side by side, "
        "or mistake rates of checkpoints",
        description=(
            "With a run folder (zeroplay selfplay or zeroplay pg --run DIR): PNG plots of its "
            "metrics.jsonl (strength against wall time, losses, entropies, self-play "
            "throughput, promotions), written into DIR/report unless --out says otherwise. "
            "With several zeroplay pg run folders of one game: their learning curves on one "
            "figure per x-axis, one line per run labelled by its method (and seed where "
            "methods repeat): the raw policy's optimal-move rate against games played and "
            "against wall time (board games), or the mean return of the last 100 episodes "
            "against environment steps and wall time (CartPole), into ./report unless --out "
            "says otherwise. With checkpoint files and --game: zeroplay eval on each (same "
            "options), a table and a plot of mistake rate by stage with 95% intervals. "
            "Needs matplotlib (pip install 'zeroplay[report]')."
        ),
    )
    report.add_argument("paths", nargs="+", metavar="RUN|CHECKPOINT",
                        help="one run folder, several pg run folders, or checkpoint files")
    report.add_argument("--out", metavar="DIR", default=None,
                        help="where the PNGs go (default: RUN/report, or ./report for "
                        "several runs or checkpoints)")
    _add_game(report, required=False)
    _add_position_options(report)


def _add_agent(parser: argparse.ArgumentParser, role: str) -> None:
    """--agent, --sims and --seed: the options of every command that plays one agent."""
    parser.add_argument(
        "--agent", default=None,
        help=f"{role}: {AGENT_HELP} (default: the shipped checkpoint for the game)",
    )
    _add_sims(parser)
    parser.add_argument("--seed", type=int, default=None, help="random seed (reproducible)")


def _add_selfplay(commands) -> None:
    selfplay = commands.add_parser(
        "selfplay",
        help="train a network by self-play (starts or resumes a run folder)",
        description=(
            "Train by self-play: each iteration plays games with the best network, trains "
            "the latest on the replay window, gates it against the best where the "
            "configuration asks (Connect Four and tic-tac-toe promote every network), and "
            "logs its mistake rate against perfect play. DIR holds the configuration, "
            "checkpoints, metrics and samples; running the same command again resumes. "
            "Ctrl-C, a crash or kill -9 loses at most the iteration in progress."
        ),
    )
    _add_game(selfplay)
    selfplay.add_argument("--run", required=True, metavar="DIR", help="the run folder")
    selfplay.add_argument("--config", metavar="FILE",
                          help="a TOML configuration for a new run (default: the game's); "
                          "resuming with one that differs from the run's is refused")
    selfplay.add_argument("--override-config", action="store_true",
                          help="resume with --config's settings where they differ from the "
                          "run's (not the network's), recorded in DIR/config.toml and "
                          "DIR/config_changes.jsonl")
    selfplay.add_argument("--init", metavar="CHECKPOINT",
                          help="start a new run from these weights (e.g. a shipped "
                          "checkpoint) instead of a random network")
    selfplay.add_argument("--iterations", type=_positive, default=None,
                          help="stop when the run has this many iterations (default: config)")
    selfplay.add_argument("--budget-minutes", type=float, default=None, metavar="M",
                          help="a time budget for a new run (recorded as its budget_minutes "
                          "setting; 0: none): it stops at the first iteration past M "
                          "minutes of its own time, and its learning rate decays as far as "
                          "the budget is spent when that is further than the iterations "
                          "are, so a slow machine still ends on the schedule's last rates")
    selfplay.add_argument("--device", default=None, help="torch device (default: cuda if "
                          "available, else cpu)")
    selfplay.add_argument("--precision", choices=PRECISIONS, default="auto",
                          help="the network's number format: auto (default) is bfloat16 on "
                          "a CPU with AMX or a CUDA GPU with bfloat16, where it is several "
                          "times faster, and float32 elsewhere")
    selfplay.add_argument("--quiet", action="store_true", help="no progress bars or lines")
    actors = selfplay.add_argument_group(
        "self-play actors",
        "By default this process alternates self-play and training. With --workers or "
        "--ray, actors (each with its own copy of the best network) play while the learner "
        "trains; an actor that dies, hangs or garbles is replaced and its unfinished batch "
        "played again from its seed (the run is the same for a seed whatever the timing).")
    actors.add_argument("--workers", type=_positive, default=0, metavar="N",
                        help="N local actor processes (with --ray: N Ray actors; default "
                        "there: one per CPU of the cluster, less one for the learner)")
    actors.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                        help="actors as Ray actors: alone, on a Ray of their own on this "
                        "machine; with ADDRESS (host:port, or 'auto' for the one 'ray start "
                        "--head' started here), on that cluster (pip install -e '.[ray]')")
    actors.add_argument("--actor-device", default=None, metavar="DEVICE",
                        help="the actors' torch device: cpu, cuda, cuda:N (default: cuda "
                        "with --actor-gpus, else cpu)")
    actors.add_argument("--actor-games", type=_positive, default=None, metavar="N",
                        help="games an actor plays at once (its batch; default: the "
                        "iteration's games shared out; a GPU wants far more)")
    actors.add_argument("--actor-threads", type=_positive, default=1, metavar="N",
                        help="torch threads in each actor (default 1)")
    actors.add_argument("--actor-cpus", type=float, default=1.0, metavar="N",
                        help="Ray: CPUs reserved for each actor (default 1)")
    actors.add_argument("--actor-gpus", type=float, default=0.0, metavar="N",
                        help="Ray: GPUs reserved for each actor (default 0; e.g. 0.25 "
                        "shares one GPU among four)")
    actors.add_argument("--actor-timeout", type=float, default=0.0, metavar="SECONDS",
                        help="seconds an actor may take over a batch before it is presumed "
                        "hung, killed and replaced (default: 5 times the slowest batch so "
                        "far, at least 60; an actor's first batch gets 120 more)")


PG_ALGORITHMS = ("reinforce", "a2c", "a3c", "ppo", "trpo", "alphago")


def _add_pg(commands) -> None:
    pg = commands.add_parser(
        "pg",
        help="train by a policy-gradient method: REINFORCE, A2C, A3C, PPO, TRPO, AlphaGo",
        description=(
            "Train the two-headed network by a policy-gradient method. Board games: the "
            "learner samples its moves against a pool of its past selves (rewards +1/0/-1 "
            "at the end, illegal moves masked), one update per batch of games; DIR holds "
            "config.toml, metrics.jsonl, the checkpoints (best.pt: the one to use, e.g. "
            "'zeroplay eval DIR/best.pt --sims 0') and state.json; the same command resumes, "
            "Ctrl-C stops at a consistent state. --env cartpole: every method but alphago on "
            "Gymnasium's CartPole-v1 (pip install 'zeroplay[pg]'), until solved with "
            "--set stop_when_solved=true (the last 100 episodes average 475) or the recipe's "
            "steps or episodes; DIR gets config.json, metrics.jsonl, summary.json and "
            "policy.pt. A new run starts from the method's "
            "recipe for the game (games/<name>.pg.toml, zeroplay/pg/cartpole.toml; the table "
            "in docs/PG.md); settings override it: config.toml's keys, e.g. "
            "--set update.entropy_beta=0.02 --set ppo.epsilon=0.1 (README: 'zeroplay pg')."
        ),
    )
    pg.add_argument("--algo", choices=PG_ALGORITHMS, required=True,
                    help="reinforce (Monte Carlo returns), a2c (GAE advantages, synchronous "
                    "actors), a3c (asynchronous actor processes), ppo (clipped surrogate), "
                    "trpo (KL-constrained natural gradient), alphago (reinforce against "
                    "the pool, then a value network on its games)")
    where = pg.add_mutually_exclusive_group(required=True)
    where.add_argument("--game", choices=GAME_NAMES, help="a board game: %(choices)s")
    where.add_argument("--env", choices=("cartpole",),
                       help="a single-agent environment: cartpole (not alphago)")
    pg.add_argument("--run", metavar="DIR", help="the run folder (needed with --game; with "
                    "--env, where the metrics and the policy go)")
    pg.add_argument("--iterations", type=_positive, default=None,
                    help="stop when the run has this many updates (default: config)")
    pg.add_argument("--minutes", type=_minutes, default=None, metavar="M",
                    help="stop at the first save after M minutes of this session")
    pg.add_argument("--baseline", choices=("none", "value"), default=None,
                    help="reinforce: none (plain returns) or value (advantage G - V(s), "
                    "the default)")
    pg.add_argument("--seed", type=_non_negative, default=None, help="random seed of a new "
                    "run (default 0)")
    pg.add_argument("--config", metavar="FILE", help="a TOML file of settings for a new run")
    pg.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="one setting for a new run, e.g. pool.size=20 (repeatable); "
                    "resuming with settings (--config, --set, --seed, --baseline) that "
                    "give another configuration than the run's is refused")
    pg.add_argument("--override-config", action="store_true",
                    help="resume with those settings where they differ from the run's (not "
                    "algo, game or the network's), recorded in DIR/config.toml and "
                    "DIR/config_changes.jsonl")
    pg.add_argument("--episodes", type=_positive, default=None,
                    help="cartpole: stop after this many episodes (default: the recipe's)")
    pg.add_argument("--threads", type=_positive, default=1,
                    help="torch threads (default 1; a3c's actors always use 1 each)")
    pg.add_argument("--quiet", action="store_true", help="no progress bars or lines")


def _positive(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return int(text)


def _non_negative(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return int(text)


def _positive_amount(unit: str):
    """An argparse type: a finite number of ``unit`` above 0."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = -1.0
        if not 0 < value < float("inf"):
            raise argparse.ArgumentTypeError(f"expected a number of {unit} > 0, got {text!r}")
        return value
    return parse


_seconds = _positive_amount("seconds")
_minutes = _positive_amount("minutes")


def _search_mode(text: str) -> str:
    if text not in SEARCH_MODES:
        raise argparse.ArgumentTypeError(
            f"expected one of {', '.join(SEARCH_MODES)}, got {text!r}")
    return text


def _per_agent(parse):
    """``X`` for both agents of a match, or ``X,Y``: X for A and Y for B."""

    def parse_pair(text: str) -> tuple:
        parts = text.split(",")
        if len(parts) > 2:
            raise argparse.ArgumentTypeError(f"expected X or X,Y (A's, B's), got {text!r}")
        values = tuple(parse(part.strip()) for part in parts)
        return values if len(values) == 2 else values * 2

    return parse_pair


def _add_sims(parser: argparse.ArgumentParser, per_agent: bool = False) -> None:
    """The agent options; ``per_agent`` (a match): --sims and --search may be X,Y."""
    pair = _per_agent if per_agent else (lambda parse: parse)
    each = " (X,Y: X for A, Y for B)" if per_agent else ""
    parser.add_argument("--time", type=_seconds, default=None, metavar="SECONDS",
                        help="perfect agent: the solver's time a move (default 1); where "
                        "it cannot prove every move in time (Connect Four openings), the "
                        "shipped network's search plays that move")
    parser.add_argument("--sims", type=pair(_non_negative), default=None,
                        help="simulations a move for checkpoint agents (0 = the raw policy) "
                        f"and a bare 'mcts'; mcts:N keeps its N{each}")
    parser.add_argument("--rollout-weight", type=float, default=None, metavar="W",
                        help="checkpoint agents: leaf value = (1-W) x network value + W x "
                        "mean of 4 random playouts (default 0.5 for connect4, 0 for "
                        "tictactoe; 0 = the network alone)")
    parser.add_argument("--search", type=pair(_search_mode), default=None,
                        metavar="{" + ",".join(SEARCH_MODES) + "}",
                        help="tree search of checkpoint and mcts agents: puct (AlphaZero's, "
                        "the default) or gumbel (Gumbel root search with sequential "
                        f"halving){each}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        from zeroplay.util import threads

        # Before torch loads (the commands import it): idle OpenMP threads must sleep, not
        # spin, or a busy machine runs many times slower (issue 33).
        threads.prepare_process()
        if args.command == "analyze":
            from zeroplay.cli.analyze import run
        elif args.command == "play":
            from zeroplay.cli.play import run
        elif args.command == "arena":
            from zeroplay.cli.arena import run
        elif args.command == "bench":
            from zeroplay.cli.bench import run
        elif args.command == "selfplay":
            from zeroplay.cli.selfplay import run
        elif args.command == "pg":
            from zeroplay.cli.pg import run
        elif args.command == "eval":
            from zeroplay.cli.eval import run
        elif args.command == "report":
            from zeroplay.cli.report import run
        elif args.command == "serve":
            from zeroplay.cli.serve import run
        else:
            parser.error(f"unknown command {args.command}")
        if args.command != "report":  # report needs no torch
            threads.set_torch_threads()
        return run(args)
    except UserError as error:
        print(f"zeroplay {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0
    except OSError as error:  # a file that cannot be read or written: say which, in one line
        print(f"zeroplay {args.command}: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
