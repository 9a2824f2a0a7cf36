"""Learning curves of several ``zeroplay pg`` runs side by side (``zeroplay report RUN RUN
...``): one figure per x-axis, one line per run, labelled by its method (and its seed where
several runs share a method).

* a board game's run (``config.toml`` with ``algo``): the raw policy's optimal-move rate at
  each evaluation (``evaluation.optimal_rate`` in ``metrics.jsonl``) against the games the
  learner has played (its games against the pool, ``vs_pool``) and against the run's own
  clock (``elapsed``);
* a CartPole run (``config.json`` and ``summary.json``): the mean return of the last 100
  episodes (the window of CartPole-v1's solved criterion, mean >= 475) against environment
  steps and against wall time (``elapsed``, written since zeroplay pg records it).

The runs of one call are of one game: a mix of games, or of pg and self-play runs, is a
one-line ``UserError``. The run folders are read as files; nothing of ``zeroplay.pg`` is
imported.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from zeroplay.evaluate.report import finish_figure, pyplot, read_metrics, wall_minutes
from zeroplay.util.errors import UserError

if TYPE_CHECKING:  # matplotlib is optional (the report extra): for annotations only
    from matplotlib.figure import Figure

CARTPOLE = "cartpole"
SOLVED_RETURN = 475.0  # CartPole-v1 is solved at a mean return >= 475 over 100 episodes
RETURN_WINDOW = 100


@dataclass(frozen=True)
class RunKind:
    """What a run folder holds: ``kind`` "pg" (a board game's), "cartpole" or "selfplay"."""

    folder: Path
    kind: str
    game: str
    method: str = ""  # the algorithm, ", no baseline" added for plain returns
    seed: int = 0


@dataclass(frozen=True)
class Curve:
    """One run's points: its progress (games played, or environment steps), its wall time in
    minutes (None: not recorded) and its values (optimal-move rate 0-1, or mean return)."""

    run: RunKind
    progress: np.ndarray
    minutes: np.ndarray | None
    values: np.ndarray
    # board games: the share of its games against random that the raw policy lost at each
    # evaluation (exact where the game was enumerated; NaN where none); None for CartPole
    lost: np.ndarray | None = None


def run_kind(folder: Path) -> RunKind:
    """The kind of run in ``folder``, from its configuration file."""
    folder = Path(folder)
    if (folder / "config.toml").is_file():
        try:
            data = tomllib.loads((folder / "config.toml").read_text())
        except tomllib.TOMLDecodeError as error:
            raise UserError(f"{folder / 'config.toml'}: not valid TOML: {error}") from None
        game = str(data.get("game", "?"))
        if "algo" not in data:
            return RunKind(folder, "selfplay", game)
        baseline = data.get("update", {}).get("baseline")
        return RunKind(folder, "pg", game, _method(str(data["algo"]), baseline),
                       int(data.get("seed", 0)))
    if (folder / "config.json").is_file() and (folder / "summary.json").is_file():
        try:
            data = json.loads((folder / "config.json").read_text())
        except json.JSONDecodeError as error:
            raise UserError(f"{folder / 'config.json'}: not JSON ({error.msg})") from None
        return RunKind(folder, CARTPOLE, CARTPOLE,
                       _method(str(data.get("algo", "reinforce")), data.get("baseline")),
                       int(data.get("seed", 0)))
    raise UserError(f"{folder}: not a run folder (no config.toml, nor a CartPole run's "
                    "config.json and summary.json)")


def _method(algo: str, baseline: object) -> str:
    return f"{algo}, no baseline" if baseline == "none" and algo == "reinforce" else algo


def check_comparable(runs: list[RunKind]) -> None:
    """One kind of pg run and one game, or a one-line ``UserError`` naming two that differ."""
    first = runs[0]
    if all(run.kind == "selfplay" for run in runs):  # as before: one self-play run a call
        raise UserError(f"{first.folder}: a folder; give one run folder alone, or checkpoint "
                        "files (several folders: zeroplay pg runs, drawn side by side)")
    for run in runs[1:]:
        if "selfplay" in (run.kind, first.kind) and run.kind != first.kind:
            selfplay, pg = (run, first) if run.kind == "selfplay" else (first, run)
            raise UserError(f"{selfplay.folder} is a self-play run, {pg.folder} a pg run: "
                            "several folders are pg runs of one game, drawn side by side")
        if run.game != first.game:
            raise UserError(f"{first.folder} is a {first.game} run, {run.folder} a {run.game} "
                            "run: give one game's runs a call")


def labels(runs: list[RunKind]) -> list[str]:
    """Each run's method, with its seed where several runs share the method (and its
    folder's name where they share that too)."""
    methods = [run.method for run in runs]
    out = [f"{run.method}, seed {run.seed}" if methods.count(run.method) > 1 else run.method
           for run in runs]
    return [f"{label} ({run.folder.name})" if out.count(label) > 1 else label
            for label, run in zip(out, runs, strict=True)]


def board_curve(run: RunKind) -> Curve:
    """The optimal-move rate at each evaluation, against the games played so far."""
    records = read_metrics(run.folder)
    games = np.cumsum([sum(int(r.get("vs_pool", {}).get(k, 0))
                           for k in ("wins", "draws", "losses")) for r in records])
    minutes = wall_minutes(records)
    at = [i for i, r in enumerate(records)
          if isinstance((r.get("evaluation") or {}).get("optimal_rate"), int | float)]
    if not at:
        raise UserError(f"{run.folder}: no optimal-move rate in metrics.jsonl yet (no "
                        "evaluation, or a game without labelled positions)")
    values = np.array([records[i]["evaluation"]["optimal_rate"] for i in at], dtype=float)
    lost = np.array([_lost_to_random(records[i]["evaluation"]) for i in at], dtype=float)
    return Curve(run, games[at].astype(float), minutes[at], values, lost)


def _lost_to_random(evaluation: dict) -> float:
    """The share of games an evaluation lost to random: exact where the game was enumerated
    (``exact_vs_random``), else its sample's; NaN where it played none."""
    exact = evaluation.get("exact_vs_random")
    if exact is not None:
        return float(exact["losses"])
    match = evaluation.get("vs_random") or {}
    return match["losses"] / match["games"] if match.get("games") else np.nan


def cartpole_curve(run: RunKind) -> Curve:
    """The mean return of the last ``RETURN_WINDOW`` episodes after each episode, against
    environment steps."""
    path = run.folder / "metrics.jsonl"
    if not path.is_file():
        raise UserError(f"{run.folder}: no metrics.jsonl")
    episodes = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            raise UserError(f"{path}: line {number}: not JSON ({error.msg})") from None
        if not isinstance(record, dict) or not isinstance(record.get("length"), int):
            raise UserError(f"{path}: line {number}: expected an object with 'length'")
        episodes.append(record)
    if not episodes:
        raise UserError(f"{path}: no episodes recorded")
    returns = np.array([r["length"] for r in episodes], dtype=float)  # 1 a step balanced
    # environment steps when each episode ended: recorded (several environments step
    # together), or else the episodes' own steps one after another (a run of one)
    recorded = [r.get("steps") for r in episodes]
    steps = (np.array(recorded, dtype=float) if all(isinstance(n, int) for n in recorded)
             else np.cumsum(returns))
    totals = np.cumsum(returns)
    window = np.minimum(np.arange(1, len(returns) + 1), RETURN_WINDOW)
    shifted = np.concatenate([[0.0], totals])[np.arange(1, len(returns) + 1) - window]
    clock = [r.get("elapsed") for r in episodes]
    minutes = (np.array(clock, dtype=float) / 60.0
               if all(isinstance(t, int | float) for t in clock) else None)
    return Curve(run, steps, minutes, (totals - shifted) / window)


def plot_curves(curves: list[Curve], names: list[str], by_time: bool) -> Figure:
    """The curves on one figure, against wall time (``by_time``) or progress; a board game's
    with a second panel below: the share of games lost to random at each evaluation."""
    plt = pyplot()
    cartpole = curves[0].run.kind == CARTPOLE
    if cartpole:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        axes = [ax]
    else:
        fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True,
                                 gridspec_kw={"height_ratios": (3, 2)})
        ax = axes[0]
    for curve, name in zip(curves, names, strict=True):
        if by_time and curve.minutes is None:
            continue
        x = curve.minutes if by_time else curve.progress
        y = curve.values if cartpole else 100.0 * curve.values
        ax.plot(x, y, "-" if cartpole else "o-", markersize=3, label=name)
        if not cartpole:
            axes[1].plot(x, 100.0 * curve.lost, "o-", markersize=3, label=name)
    game = curves[0].run.game
    against = ("wall time" if by_time else "environment steps" if cartpole
               else "games played")
    if cartpole:
        ax.axhline(SOLVED_RETURN, color="grey", linestyle=":", linewidth=1,
                   label=f"solved ({SOLVED_RETURN:g})")
        ax.set_ylabel(f"mean return, last {RETURN_WINDOW} episodes")
        ax.set_title(f"CartPole-v1: mean return against {against}")
    else:
        lowest = min(float(np.nanmin(curve.values)) for curve in curves)
        ax.set_ylim(max(0.0, 10.0 * np.floor(10.0 * lowest) - 2.0), 100)
        ax.set_ylabel("optimal moves of the raw policy (%)")
        ax.set_title(f"{game}: the raw policy's optimal-move rate against {against}")
        # linear up to 0.1%, logarithmic above: a policy that never loses sits on 0, and
        # 0.1% and 20% both stay readable
        axes[1].set_yscale("symlog", linthresh=0.1)
        axes[1].set_ylim(bottom=0)
        axes[1].set_ylabel("games lost to random (%)\n(exact where enumerated)")
    ax.set_xlim(left=0)
    axes[-1].set_xlabel("wall time (minutes, each run's own clock)" if by_time else
                        "environment steps" if cartpole else
                        "games played by the learner (against its pool)")
    return fig


def _with_axes(fig: Figure) -> tuple[Figure, list]:
    return fig, fig.axes


def report_curves(folders: list[Path], out: Path | str | None = None
                  ) -> tuple[list[Path], list[str]]:
    """The figures of ``folders``' learning curves, written into ``out`` (default
    ``./report``): the paths written, and a line for each run left out of one."""
    runs = [run_kind(folder) for folder in folders]
    check_comparable(runs)
    curves = [cartpole_curve(run) if run.kind == CARTPOLE else board_curve(run)
              for run in runs]
    names = labels(runs)
    pyplot()  # fail early, with the install line, before anything is written
    folder = Path(out) if out is not None else Path("report")
    folder.mkdir(parents=True, exist_ok=True)
    game = runs[0].game
    progress = "steps" if game == CARTPOLE else "games"
    written = [finish_figure(*_with_axes(plot_curves(curves, names, False)),
                             folder / f"curves_{game}_{progress}.png")]
    skipped = [f"{curve.run.folder} from curves_{game}_time.png: its metrics.jsonl has no "
               "wall time ('elapsed')" for curve in curves if curve.minutes is None]
    if len(skipped) < len(curves):
        written.append(finish_figure(*_with_axes(plot_curves(curves, names, True)),
                                     folder / f"curves_{game}_time.png"))
    return written, skipped
