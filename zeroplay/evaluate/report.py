"""PNG plots: a run folder's ``metrics.jsonl``, and checkpoints' mistake rates by stage.

matplotlib (the ``report`` extra) is imported only when a plot is drawn, with the Agg
backend (no display needed).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from zeroplay.evaluate.mistakes import STAGES, Evaluation, MistakeCount
from zeroplay.util.errors import UserError
from zeroplay.util.stats import wilson_interval

if TYPE_CHECKING:  # matplotlib is optional (the report extra): for annotations only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

INSTALL_HINT = "plots need matplotlib: pip install 'zeroplay[report]'"
STAGE_COLOURS = {"opening": "tab:green", "middle": "tab:orange", "end": "tab:purple"}


def pyplot() -> ModuleType:
    """matplotlib's pyplot on the Agg backend; ``UserError`` with the install line if absent."""
    try:
        import matplotlib
    except ImportError:
        raise UserError(INSTALL_HINT) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_metrics(run: Path | str) -> list[dict]:
    """The records of ``RUN/metrics.jsonl`` (``UserError`` naming the line of a bad one)."""
    path = Path(run) / "metrics.jsonl"
    if not Path(run).is_dir():
        raise UserError(f"{run}: not a folder (expected a run folder or checkpoint files)")
    if not path.is_file():
        raise UserError(f"{run}: no metrics.jsonl (not a run folder, or no iteration done)")
    records = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            raise UserError(f"{path}: line {number}: not JSON ({error.msg})") from None
        if not isinstance(record, dict) or "iteration" not in record:
            raise UserError(f"{path}: line {number}: expected an object with 'iteration'")
        records.append(record)
    if not records:
        raise UserError(f"{path}: no iterations recorded yet")
    return records


def _get(record: dict, *keys: str) -> Any:
    """``record[k1][k2]...``, or None where any level is missing or null."""
    value: Any = record
    for key in keys:
        if not isinstance(value, dict) or value.get(key) is None:
            return None
        value = value[key]
    return value


def _series(records: list[dict], *keys: str) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the records that have ``keys`` and the values there (floats)."""
    pairs = [(i, _get(r, *keys)) for i, r in enumerate(records)]
    pairs = [(i, float(v)) for i, v in pairs if isinstance(v, int | float)]
    if not pairs:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    index, values = zip(*pairs, strict=True)
    return np.array(index), np.array(values)


def is_pg_run(records: list[dict]) -> bool:
    """Whether the records are a ``zeroplay pg`` run's (no self-play or gating; the time so
    far in ``elapsed``, ``seconds`` a number) rather than a ``zeroplay selfplay`` run's."""
    return not any("selfplay" in r or "promoted" in r for r in records) \
        and any("elapsed" in r for r in records)


def wall_minutes(records: list[dict]) -> np.ndarray:
    """Wall time at the end of each iteration, in minutes: the run's own clock where every
    record has it (``wall_seconds``, pg's ``elapsed``: resumes add up, loading included),
    else the cumulative ``seconds.total``."""
    for key in ("wall_seconds", "elapsed"):
        clock = [r.get(key) for r in records]
        if all(isinstance(value, int | float) for value in clock):
            return np.array(clock, dtype=float) / 60.0
    seconds = [float(_get(r, "seconds", "total") or 0.0) for r in records]
    return np.cumsum(seconds) / 60.0


def finish_figure(fig: Figure, axes: Axes | Sequence[Axes] | np.ndarray, path: Path) -> Path:
    """Grid and legends on every axis, then the figure saved to ``path`` and closed (every
    plot here ends so, the benchmarks' too)."""
    for ax in np.atleast_1d(axes):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0] and ax.get_legend() is None:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


SCORE_MARGIN = 0.04  # a score axis runs a little past 0 and 1, so that markers there show


def _from_zero(ax: Axes) -> None:
    """The y axis from 0 to a little above the highest point drawn: matplotlib's own top
    margin is a share of the data's range, which leaves a marker on a flat line cut in half
    once the axis starts at 0."""
    top = float(ax.dataLim.y1)  # of everything drawn in data coordinates (bands included)
    ax.set_ylim(0, 1.08 * top if np.isfinite(top) and top > 0 else 1.0)


def _whole_iterations(ax: Axes) -> None:
    """Ticks at whole iterations only (a short run's axis would read 1.25, 1.5, ...)."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _mark_promotions(ax, records: list[dict], iterations: np.ndarray) -> None:
    """Faint vertical lines at the iterations whose network was promoted (none when every
    network was: then they say nothing)."""
    promoted = [it for it, r in zip(iterations, records, strict=True) if r.get("promoted")]
    if not promoted or len(promoted) == len(records):
        return
    for index, iteration in enumerate(promoted):
        ax.axvline(iteration, color="tab:green", alpha=0.35, linewidth=1, zorder=0,
                   label="promoted" if index == 0 else None)


def score_series(records: list[dict]) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """The match scores on one fixed scale, each as (label, record indices, scores, games):
    a self-play run's fixed opponent (``evaluation``), a pg run's matches against random
    and perfect play (``evaluation.vs_random`` / ``vs_perfect``)."""
    series = []
    at, scores = _series(records, "evaluation", "score")
    if len(scores):
        opponent = _get(records[at[-1]], "evaluation", "opponent") or "fixed opponent"
        games = np.array([_get(records[i], "evaluation", "games") or 0 for i in at])
        series.append((f"against {opponent}", at, scores, games))
    for name in ("random", "perfect"):
        at, scores = _series(records, "evaluation", f"vs_{name}", "score")
        if len(scores):
            games = np.array([_get(records[i], "evaluation", f"vs_{name}", "games") or 0
                              for i in at])
            series.append((f"against {name} play", at, scores, games))
    return series


def plot_strength(records: list[dict], path: Path) -> Path | None:
    """Scores on a fixed scale (a fixed opponent; pg: random and perfect play) and the
    mistake rate against perfect play (pg: 1 - its optimal-move rate) against wall time
    (None: none of them was recorded)."""
    minutes = wall_minutes(records)
    scores = score_series(records)
    rate_at, rates = _series(records, "ground_truth", "mistake_rate")
    optimal_at, optimal = _series(records, "evaluation", "optimal_rate")
    panels = [p for p, present in (("score", len(scores)), ("mistakes", len(rates)),
                                   ("optimal", len(optimal))) if present]
    if not panels:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 3.6 * len(panels)), sharex=True,
                             squeeze=False)
    axes = axes[:, 0]
    for ax, panel in zip(axes, panels, strict=True):
        if panel == "score":
            for label, at, values, games in scores:
                points = values * games
                low, high = zip(*(wilson_interval(p, g) if g else (v, v)
                                  for p, g, v in zip(points, games, values, strict=True)),
                                strict=True)
                ax.errorbar(minutes[at], values, yerr=[values - low, np.array(high) - values],
                            fmt="o-", capsize=3, label=f"score {label} (95% interval)")
            ax.axhline(0.5, color="grey", linestyle=":", linewidth=1)
            ax.set_ylim(-SCORE_MARGIN, 1 + SCORE_MARGIN)
            ax.set_ylabel("score (win 1, draw 1/2)")
            ax.set_title("Strength against wall time: score "
                         + " and ".join(label for label, *_ in scores))
        elif panel == "mistakes":
            ax.plot(minutes[rate_at], 100 * rates, "o-", color="black",
                    label="raw network, all positions")
            _, low = _series(records, "ground_truth", "mistake_rate_low")
            _, high = _series(records, "ground_truth", "mistake_rate_high")
            if len(low) == len(high) == len(rates):
                ax.fill_between(minutes[rate_at], 100 * low, 100 * high, color="grey",
                                alpha=0.25, label="95% interval")
            possible_at, possible = _series(records, "ground_truth", "mistake_rate_possible")
            if len(possible):
                ax.plot(minutes[possible_at], 100 * possible, "s--", color="tab:red",
                        markersize=4, label="raw network, mistake-possible positions")
            for stage in STAGES:
                at, values = _series(records, "ground_truth", "stages", stage)
                if len(values):
                    ax.plot(minutes[at], 100 * values, ".-", linewidth=1,
                            color=STAGE_COLOURS[stage], label=f"{stage} (all positions)")
            _from_zero(ax)
            ax.set_ylabel("mistake rate (%)")
            count = _get(records[rate_at[-1]], "ground_truth", "positions")
            suffix = f", {count} positions" if count else ""
            ax.set_title(f"Mistakes against perfect play{suffix} (lower is better)")
        else:  # a pg run's share of labelled positions where the raw policy keeps the outcome
            ax.plot(minutes[optimal_at], 100 * (1 - optimal), "o-", color="black",
                    label="raw policy, all positions")
            _from_zero(ax)
            ax.set_ylabel("mistake rate (%)")
            count = _get(records[optimal_at[-1]], "evaluation", "positions")
            suffix = f", {count} positions" if count else ""
            ax.set_title(f"Mistakes against perfect play{suffix}: 1 - optimal-move rate "
                         "(lower is better)")
    axes[-1].set_xlim(left=0)
    axes[-1].set_xlabel("wall time (minutes, the run's own clock)")
    return finish_figure(fig, axes, path)


def plot_losses(records: list[dict], path: Path) -> Path:
    """Policy and value loss against iteration (value loss also by game stage)."""
    plt = pyplot()
    pg = is_pg_run(records)
    iterations = np.array([r["iteration"] for r in records])
    fig, (policy_ax, value_ax) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    at, values = _series(records, "policy_loss")
    policy_ax.plot(iterations[at], values, color="tab:blue", label="policy loss")
    if pg:  # a policy-gradient surrogate: its sign is the advantages', not a cross-entropy
        policy_ax.axhline(0, color="grey", linestyle=":", linewidth=1)
        policy_ax.set_ylabel("surrogate loss")
        policy_ax.set_title("Policy loss (the policy-gradient surrogate, one update an "
                            "iteration)")
    else:
        policy_ax.set_ylabel("cross-entropy (nats)")
        policy_ax.set_title("Policy loss (training batches, mean over the iteration)")
    if not len(values) or values.min() >= 0:
        _from_zero(policy_ax)
    _mark_promotions(policy_ax, records, iterations)
    at, values = _series(records, "value_loss")
    value_ax.plot(iterations[at], values, color="black", linewidth=2, label="value loss, all")
    stages = False
    for stage in STAGES:
        at, values = _series(records, "value_loss_by_stage", stage)
        if len(values):
            stages = True
            value_ax.plot(iterations[at], values, "--", color=STAGE_COLOURS[stage],
                          label=f"{stage}")
    _mark_promotions(value_ax, records, iterations)
    value_ax.set_ylabel("mean squared error")
    value_ax.set_title("Value loss, overall and by game stage" if stages else "Value loss")
    _from_zero(value_ax)
    value_ax.set_xlabel("iteration")
    _whole_iterations(value_ax)
    return finish_figure(fig, (policy_ax, value_ax), path)


def plot_entropy(records: list[dict], path: Path) -> Path:
    """The network's policy entropy against its training targets' entropy (pg: the
    learner's policy entropy alone)."""
    plt = pyplot()
    iterations = np.array([r["iteration"] for r in records])
    fig, ax = plt.subplots(figsize=(8, 4))
    pg = is_pg_run(records)
    lines = ((("entropy", "learner's policy", "tab:blue"),) if pg else
             (("policy_entropy", "network policy", "tab:blue"),
              ("target_entropy", "search targets (visit counts)", "tab:red")))
    for key, label, colour in lines:
        at, values = _series(records, key)
        ax.plot(iterations[at], values, color=colour, label=label)
    _from_zero(ax)
    ax.set_xlabel("iteration")
    ax.set_ylabel("entropy (nats)")
    ax.set_title("Policy entropy of the learner's moves (one update an iteration)" if pg
                 else "Policy entropy against target entropy (training batches)")
    _whole_iterations(ax)
    return finish_figure(fig, ax, path)


PART_COLOURS = {"selfplay": "tab:blue", "training": "tab:orange", "arena": "tab:green",
                "other": "tab:grey", "play": "tab:blue", "update": "tab:orange"}


def time_parts(records: list[dict]) -> dict[str, np.ndarray]:
    """Each iteration's seconds by part, which add up to its ``seconds.total``: self-play,
    training, arena (gating and evaluation matches) and the rest (ground truth, held-out
    losses); pg: the games against the pool and the rest of the update."""
    if is_pg_run(records):
        total = np.array([float(r.get("seconds") or 0.0) for r in records])
        play = np.array([float(r.get("play_seconds") or 0.0) for r in records])
        return {"play": play, "update": np.maximum(total - play, 0.0)}
    parts = {part: np.array([float(_get(r, "seconds", part) or 0.0) for r in records])
             for part in ("selfplay", "training", "arena")}
    total = np.array([float(_get(r, "seconds", "total") or 0.0) for r in records])
    parts["other"] = np.maximum(total - sum(parts.values()), 0.0)
    return parts


def positions_per_second(records: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Self-play's positions a second (pg: positions played against the pool a second of
    the iteration), as record indices and values."""
    at, values = _series(records, "selfplay", "positions_per_second")
    if len(values) or not is_pg_run(records):
        return at, values
    pairs = [(i, r["positions"] / r["seconds"]) for i, r in enumerate(records)
             if isinstance(r.get("positions"), int | float)
             and isinstance(r.get("seconds"), int | float) and r["seconds"] > 0]
    if not pairs:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    index, rates = zip(*pairs, strict=True)
    return np.array(index), np.array(rates, dtype=float)


BAR_LABELS_UP_TO = 30  # iterations; more bars than that leave no room for their totals
HEADROOM = 1.3  # the time axis's top, in tallest bars: room for the labels and the legend


def plot_throughput(records: list[dict], path: Path) -> Path:
    """Self-play positions a second, and where each iteration's time went (stacked bars,
    each labelled with its total where there are few, the legend above the tallest)."""
    plt = pyplot()
    pg = is_pg_run(records)
    iterations = np.array([r["iteration"] for r in records])
    fig, (speed_ax, time_ax) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    at, values = positions_per_second(records)
    speed_ax.plot(iterations[at], values, "o-", markersize=3, color="tab:blue")
    _from_zero(speed_ax)
    speed_ax.set_ylabel("positions per second")
    speed_ax.set_title("Throughput of the games against the pool" if pg
                       else "Self-play throughput")
    bottom = np.zeros(len(records))
    for part, seconds in time_parts(records).items():
        if part == "other" and not seconds.any():
            continue
        time_ax.bar(iterations, seconds, bottom=bottom, color=PART_COLOURS[part], width=0.9,
                    label=part)
        bottom += seconds
    tallest = float(bottom.max()) if len(bottom) else 0.0
    if len(records) <= BAR_LABELS_UP_TO:
        for iteration, total in zip(iterations, bottom, strict=True):
            time_ax.annotate(f"{total:.3g}", (iteration, total), xytext=(0, 2),
                             textcoords="offset points", ha="center", va="bottom",
                             fontsize=7)
    time_ax.set_ylim(0, HEADROOM * tallest if tallest > 0 else 1.0)
    time_ax.legend(fontsize=8, loc="upper center", ncol=4, frameon=False)
    time_ax.set_ylabel("seconds")
    time_ax.set_xlabel("iteration")
    time_ax.set_title("Time per iteration, by part" if pg else
                      "Time per iteration, by part (evaluation matches in 'arena'; other: "
                      "ground truth, held-out losses)", fontsize=10)
    _whole_iterations(time_ax)
    return finish_figure(fig, (speed_ax, time_ax), path)


def promotions_title(records: list[dict]) -> str:
    """What gating did, in words: how many networks the arena promoted, or that none was
    played because every network is promoted (``always_promote`` with no gating games)."""
    promoted = sum(bool(r.get("promoted")) for r in records)
    gated = sum(_get(r, "arena", "score") is not None for r in records)
    if gated:
        return f"Gating: {promoted} of {gated} networks promoted by their arena score"
    if promoted == len(records):
        return (f"No gating matches (always_promote): every network promoted, "
                f"{promoted} of {len(records)}")
    return f"No gating matches: {promoted} of {len(records)} networks promoted"


def plot_promotions(records: list[dict], path: Path) -> Path | None:
    """Gating: the arena score of each new network and the best generation over time (None
    for a pg run, which has no gating)."""
    if is_pg_run(records):
        return None
    plt = pyplot()
    iterations = np.array([r["iteration"] for r in records])
    fig, (score_ax, best_ax) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    at, scores = _series(records, "arena", "score")
    promoted = np.array([bool(records[i].get("promoted")) for i in at], dtype=bool)
    for chosen, marker, colour, label in ((promoted, "o", "tab:green", "promoted"),
                                          (~promoted, "x", "tab:red", "kept the best")):
        if chosen.any():
            score_ax.plot(iterations[at][chosen], scores[chosen], marker, color=colour,
                          label=label)
    if len(at):
        score_ax.axhline(0.5, color="grey", linestyle=":", linewidth=1)
    else:  # an empty panel would look like a lost plot: say why it is empty
        score_ax.text(0.5, 0.5, "no gating games: each new network became the best "
                      "without a match", transform=score_ax.transAxes, ha="center",
                      va="center", color="dimgrey")
    score_ax.set_ylim(-SCORE_MARGIN, 1 + SCORE_MARGIN)
    score_ax.set_ylabel("score against the best")
    score_ax.set_title(promotions_title(records))
    at, best = _series(records, "best_generation")
    best_ax.step(iterations[at], best, where="post", color="black")
    _from_zero(best_ax)
    best_ax.set_ylabel("best generation")
    best_ax.set_xlabel("iteration")
    best_ax.set_title("The best network's generation")
    _whole_iterations(best_ax)
    return finish_figure(fig, (score_ax, best_ax), path)


def report_run(run: Path | str, out: Path | str | None = None) -> tuple[list[Path], list[str]]:
    """Write the run's PNGs into ``out`` (default ``RUN/report``): the paths written, and a
    line for each plot left out for want of data."""
    records = read_metrics(run)
    pyplot()  # fail early, with the install line, before anything is written
    folder = Path(out) if out is not None else Path(run) / "report"
    folder.mkdir(parents=True, exist_ok=True)
    written, skipped = [], []
    strength = plot_strength(records, folder / "strength.png")
    if strength is None:
        skipped.append("strength.png: no 'evaluation' (fixed opponent) or 'ground_truth' "
                       "(mistake rate) in metrics.jsonl")
    else:
        written.append(strength)
    written.append(plot_losses(records, folder / "losses.png"))
    written.append(plot_entropy(records, folder / "entropy.png"))
    written.append(plot_throughput(records, folder / "throughput.png"))
    promotions = plot_promotions(records, folder / "promotions.png")
    if promotions is None:
        skipped.append("promotions.png: a pg run has no gating")
    else:
        written.append(promotions)
    return written, skipped


def plot_mistakes_by_stage(evaluations: Sequence[Evaluation], labels: Sequence[str],
                           path: Path | str) -> Path:
    """Grouped bars: each evaluation's mistake rate per stage and overall, Wilson 95%
    intervals, one panel per denominator (all positions, mistake-possible ones)."""
    plt = pyplot()
    groups = [*STAGES, "overall"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=False)
    width = 0.8 / max(1, len(evaluations))
    x = np.arange(len(groups))
    for ax, possible in zip(axes, (False, True), strict=True):
        for index, (evaluation, label) in enumerate(zip(evaluations, labels, strict=True)):
            counts: list[MistakeCount] = [*(evaluation.stages[s] for s in STAGES),
                                          evaluation.overall]
            rates, lows, highs = [], [], []
            for count in counts:
                rate = count.mistake_rate_possible if possible else count.mistake_rate
                interval = count.interval_possible if possible else count.interval
                rate, (low, high) = (rate, interval) if rate is not None else (0.0, (0.0, 0.0))
                rates.append(100 * rate)
                lows.append(100 * (rate - low))
                highs.append(100 * (high - rate))
            ax.bar(x + (index - (len(evaluations) - 1) / 2) * width, rates, width,
                   yerr=[lows, highs], capsize=3, label=label)
        ax.set_xticks(x, groups)
        ax.set_ylim(bottom=0)
        ax.set_ylabel("mistake rate (%)")
        ax.set_title("of mistake-possible positions" if possible else "of all positions")
    positions = evaluations[0].positions
    fig.suptitle(f"Mistakes against perfect play, {positions.game.name}, {len(positions)} "
                 "positions (95% intervals)")
    return finish_figure(fig, axes, Path(path))
