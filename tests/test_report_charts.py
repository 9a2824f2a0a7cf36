"""Every chart of ``zeroplay report`` for a run of each kind (issue 33, item 7): a run that
gates, one that promotes every network (``always_promote``), one resumed, and a pg run. Each
is drawn from a real tiny run, and each figure is read back (titles, axes, the legend's and
the labels' places) as well as its PNG."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from saved_figures import keep_saved_figures
from tiny_runs import TINY

from zeroplay.learn.config import EvaluationConfig, GatingConfig, SelfPlayConfig

plt = pytest.importorskip("matplotlib.pyplot", reason="matplotlib is the optional 'report' extra")

from zeroplay.evaluate import report  # noqa: E402  (after the skip: report draws with matplotlib)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
GATED = replace(TINY, iterations=2,
                selfplay=SelfPlayConfig(games_per_iteration=4, simulations=8),
                training=replace(TINY.training, steps_per_iteration=2),
                gating=GatingConfig(games=2, simulations=4, opening_moves=0))
ALWAYS = replace(GATED, gating=GatingConfig(games=0, always_promote=True))
# The resumed run also measures its mistakes (50 positions), so it draws strength.png too.
RESUMED = replace(GATED, evaluation=EvaluationConfig(ground_truth_every=1,
                                                     ground_truth_positions=50))
PG_SETTINGS = {"network": {"blocks": 0, "channels": 8, "value_hidden": 8},
               "update": {"games_per_update": 8},
               "evaluation": {"every": 2, "random_games": 4, "perfect_games": 2},
               "pool": {"every": 2, "size": 2}}
RUN_CHARTS = {"losses.png", "entropy.png", "throughput.png", "promotions.png"}
EXPECTED = {"gated": RUN_CHARTS, "always": RUN_CHARTS, "resumed": RUN_CHARTS | {"strength.png"},
            "pg": {"strength.png", "losses.png", "entropy.png", "throughput.png"}}


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    from zeroplay.learn.run import Run
    from zeroplay.pg.run import PGRun

    base = tmp_path_factory.mktemp("runs")

    def selfplay(name: str, config, iterations: int) -> None:
        run = Run.open(base / name, "tictactoe", config, torch.device("cpu"), quiet=True,
                       precision="float32")
        run.run(iterations)
        run.close()

    selfplay("gated", GATED, 2)
    selfplay("always", ALWAYS, 2)
    selfplay("resumed", RESUMED, 1)
    selfplay("resumed", None, 2)  # the second session: resumed at iteration 1
    PGRun.open(base / "pg", "a2c", "tictactoe", PG_SETTINGS, quiet=True).run(4)
    return {name: base / name for name in EXPECTED}


@pytest.fixture
def drawn(monkeypatch):
    """The figures the report draws, by file name (read back after they are saved)."""
    return keep_saved_figures(monkeypatch, report)


def assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = plt.imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 500
    assert image[..., :3].std() > 0.05  # not a blank canvas


def plotted(ax) -> list[np.ndarray]:
    """The y values of the lines drawn on ``ax`` in data coordinates (not the reference
    lines: dotted levels, promotion marks that span the axes)."""
    return [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()
            if len(line.get_xdata()) and line.get_linestyle() != ":"
            and line.get_transform() is ax.transData]


@pytest.mark.parametrize("kind", sorted(EXPECTED))
def test_every_chart_of_each_kind_of_run_is_drawn_with_its_data(runs, drawn, kind, tmp_path):
    written, skipped = report.report_run(runs[kind], tmp_path)
    assert {p.name for p in written} == EXPECTED[kind]
    for path in written:
        assert_png(path)
    for name, fig in drawn.items():  # every panel shows its data, inside its axes
        for ax in fig.axes:
            lines = plotted(ax)
            bars = [patch for patch in ax.patches if patch.get_height() > 0]
            notes = [text.get_text() for text in ax.texts]  # or it says why it has none
            assert lines or bars or notes, f"{kind} {name}: an empty panel, {ax.get_title()!r}"
            low, high = ax.get_ylim()
            for values in lines:  # the highest point with room above it for its marker
                finite = values[np.isfinite(values)]
                assert low <= finite.min() and finite.max() <= high - 0.03 * (high - low), \
                    f"{kind} {name}: {ax.get_title()!r} cuts its line off"
    if kind == "pg":  # a pg run has no gating: said, not drawn as "0 of 0"
        assert skipped == ["promotions.png: a pg run has no gating"]


def test_promotions_say_what_gating_did(runs, drawn, tmp_path):
    titles = {}
    for kind in ("gated", "always", "resumed"):
        report.report_run(runs[kind], tmp_path / kind)
        titles[kind] = drawn["promotions.png"].axes[0].get_title()
    assert "0 of 0" not in titles["always"]
    assert "always_promote" in titles["always"] and "every network promoted, 2 of 2" in \
        titles["always"]
    promoted = sum(json.loads(line)["promoted"]
                   for line in (runs["gated"] / "metrics.jsonl").read_text().splitlines())
    assert titles["gated"] == f"Gating: {promoted} of 2 networks promoted by their arena score"


def steady_records(iterations: int = 12) -> list[dict]:
    """A long run's records in miniature: every iteration about as long as the others (the
    case where the tallest bars reach the top of the axis everywhere)."""
    return [{"iteration": i, "promoted": True, "best_generation": i, "policy_loss": 1.0,
             "value_loss": 0.5, "selfplay": {"positions_per_second": 200.0},
             "seconds": {"selfplay": 30.0 + i % 2, "training": 12.0, "arena": 3.0,
                         "total": 46.0 + i % 2}} for i in range(1, iterations + 1)]


@pytest.mark.parametrize("source", ["steady", "gated", "pg"])
def test_the_time_bars_their_labels_and_the_legend_fit_without_overlap(runs, drawn, tmp_path,
                                                                       source):
    records = (steady_records() if source == "steady"
               else report.read_metrics(runs[source]))
    report.plot_throughput(records, tmp_path / "throughput.png")
    fig = drawn["throughput.png"]
    time_ax = fig.axes[1]
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # closed after saving: laid out again on a canvas of its own
    canvas.draw()
    renderer = canvas.get_renderer()
    frame = time_ax.get_window_extent(renderer)
    bars = [patch.get_window_extent(renderer) for patch in time_ax.patches
            if patch.get_height() > 0]
    assert bars
    tallest = max(patch.get_y() + patch.get_height() for patch in time_ax.patches)
    assert time_ax.get_ylim()[1] > tallest
    legend = time_ax.get_legend().get_window_extent(renderer)
    for bar in bars:  # nothing covers the top of a bar
        assert bar.y1 < frame.y1 and not bar.overlaps(legend)
    labels = [text.get_window_extent(renderer) for text in time_ax.texts]
    assert len(labels) == len(records)  # each bar's total, above it and inside the axes
    for label in labels:
        assert label.y1 <= frame.y1 and not label.overlaps(legend)


def test_a_resumed_runs_wall_time_is_its_own_clock(runs):
    records = report.read_metrics(runs["resumed"])
    state = json.loads((runs["resumed"] / "state.json").read_text())
    minutes = report.wall_minutes(records)
    assert minutes[-1] == pytest.approx(state["wall_seconds"] / 60.0)
    assert np.all(np.diff(minutes) > 0)
