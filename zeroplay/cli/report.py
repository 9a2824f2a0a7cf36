"""``zeroplay report RUN`` (plots of a run folder), ``zeroplay report RUN RUN ...`` (pg runs'
learning curves side by side) or ``zeroplay report A.pt B.pt --game G`` (mistake rates of
checkpoints, by stage)."""

from __future__ import annotations

import argparse
from pathlib import Path

from zeroplay.games import get_game
from zeroplay.util.errors import UserError


def _labels(paths: list[Path]) -> list[str]:
    """Short names for the checkpoints: file names, or parent/file where those repeat."""
    names = [p.name for p in paths]
    if len(set(names)) == len(names):
        return names
    return [f"{p.parent.name}/{p.name}" if names.count(p.name) > 1 else p.name for p in paths]


def run(args: argparse.Namespace) -> int:
    from zeroplay.evaluate import report

    paths = [Path(p) for p in args.paths]
    if len(paths) == 1 and paths[0].is_dir():
        written, skipped = report.report_run(paths[0], args.out)
        for path in written:
            print(path)
        for line in skipped:
            print(f"skipped {line}")
        return 0
    if len(paths) > 1 and all(path.is_dir() for path in paths):
        from zeroplay.evaluate.curves import report_curves

        written, skipped = report_curves(paths, args.out)  # pg runs' curves side by side
        for path in written:
            print(path)
        for line in skipped:
            print(f"left out {line}")
        return 0
    for path in paths:
        if path.is_dir():
            raise UserError(f"{path}: a folder; give one run folder alone, several zeroplay pg "
                            "run folders, or checkpoint files")
    from zeroplay.net.checkpoint import CheckpointError, resolve_checkpoint, shipped_names

    # Files, or shipped networks' names (e.g. tictactoe), each labelled by its file's name.
    try:
        paths = [resolve_checkpoint(path) for path in paths]
    except CheckpointError:
        missing = next(p for p in paths if not p.is_file() and p.name.removesuffix(".pt")
                       not in shipped_names())
        raise UserError(f"{missing}: no such run folder, checkpoint file or shipped network "
                        f"(shipped: {', '.join(shipped_names())})") from None
    if args.game is None:
        raise UserError("checkpoints need --game")
    from zeroplay.cli.eval import evaluate, format_table, positions_for

    report.pyplot()  # fail early, with the install line, before the evaluations
    game = get_game(args.game)
    positions = positions_for(game, args)
    labels = _labels(paths)
    evaluations = []
    for path, label in zip(paths, labels, strict=True):
        evaluation = evaluate(str(path), game, positions, args, label)
        print(format_table(evaluation), end="\n\n", flush=True)
        evaluations.append(evaluation)
    folder = Path(args.out) if args.out else Path("report")
    folder.mkdir(parents=True, exist_ok=True)
    # The legend: each label with the agent's setting, e.g. "best.pt (raw policy)".
    legend = [e.agent.replace(path.name, label, 1)
              for e, path, label in zip(evaluations, paths, labels, strict=True)]
    print(report.plot_mistakes_by_stage(evaluations, legend, folder / "mistakes_by_stage.png"))
    return 0
