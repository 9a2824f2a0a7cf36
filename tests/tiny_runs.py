"""The one place of the small run configurations the learning tests share (module constants,
so that tests can build on them at import time and in parametrisations; ``conftest.py``
holds the shared fixtures): the smallest self-play run (tic-tac-toe, a one-block network, a
few games and steps an iteration, held-out games and gating on), the smallest
policy-gradient run, and how the tests start each in a folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from zeroplay.learn.config import (
    EvaluationConfig,
    GatingConfig,
    RunConfig,
    SelfPlayConfig,
    TrainingConfig,
    to_toml,
)
from zeroplay.learn.replay import ReplayBuffer, read_reanalysis, read_samples
from zeroplay.learn.samples import Samples
from zeroplay.net.network import NetworkConfig

TINY_NET = NetworkConfig(blocks=1, channels=8, value_hidden=8)
TINY = RunConfig(
    game="tictactoe",
    iterations=3,
    network=TINY_NET,
    selfplay=SelfPlayConfig(games_per_iteration=8, simulations=16),
    training=TrainingConfig(batch_size=32, steps_per_iteration=5, window_min_positions=60,
                            held_out_every=4),
    gating=GatingConfig(games=4, simulations=8, opening_moves=0),
    evaluation=EvaluationConfig(ground_truth_every=0),
)

# ``zeroplay pg`` settings (TOML-shaped): a network without residual blocks, 16 games an
# update, a save (and evaluation) every 2 updates, a pool of 2.
TINY_PG = {"network": {"blocks": 0, "channels": 8, "value_hidden": 8},
           "update": {"games_per_update": 16},
           "evaluation": {"every": 2, "random_games": 10, "perfect_games": 2},
           "pool": {"every": 2, "size": 2}}

CPU_FLAGS = ["--precision", "float32", "--device", "cpu"]


def set_flags(settings: dict[str, dict[str, Any]]) -> list[str]:
    """TOML-shaped ``zeroplay pg`` settings as its ``--set=SECTION.KEY=VALUE`` flags."""
    return [f"--set={section}.{key}={value}" for section, values in settings.items()
            for key, value in values.items()]


def start_selfplay_run(folder: Path, config: RunConfig = TINY):
    """A self-play run in ``folder`` (new or resumed), quiet, in float32 on the CPU."""
    from zeroplay.learn.run import Run

    return Run.open(folder, "tictactoe", config, torch.device("cpu"), quiet=True,
                    precision="float32")


def selfplay_command(folder: Path, config: RunConfig, flags: list[str],
                     env: dict | None = None) -> None:
    """``zeroplay selfplay`` on tic-tac-toe in its own process, quiet, in float32 on the CPU,
    with ``config`` (written beside ``folder``), the extra ``flags`` and environment
    variables ``env``; it must succeed."""
    config_path = folder.parent / f"{folder.name}.toml"
    config_path.write_text(to_toml(config))
    command = [sys.executable, "-m", "zeroplay.cli.main", "selfplay", "--game", "tictactoe",
               "--run", str(folder), "--config", str(config_path), "--quiet", *CPU_FLAGS,
               *flags]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "OMP_NUM_THREADS": "1", **(env or {})})
    assert done.returncode == 0, done.stderr[-2000:]


def start_pg_run(folder: Path, settings: dict = TINY_PG, algo: str = "a2c"):
    """A policy-gradient run on tic-tac-toe in ``folder`` (new or resumed), quiet."""
    from zeroplay.pg.run import PGRun

    return PGRun.open(folder, algo, "tictactoe", settings, quiet=True)


def without(value: Any, drop: Callable[[str], bool]) -> Any:
    """``value`` (JSON-shaped) without the keys ``drop`` names, at every depth: what two
    runs must agree on once their timings are left out."""
    if isinstance(value, dict):
        return {k: without(v, drop) for k, v in value.items() if not drop(k)}
    if isinstance(value, list):
        return [without(v, drop) for v in value]
    return value


TIMINGS = {"seconds", "wall_seconds", "games_per_second", "positions_per_second",
           "inference_seconds", "search_seconds"}


def folder_contents(folder: Path) -> dict:
    """What a resumed self-play run must reproduce: files present, metrics without timings,
    the state without wall time, the buffer's rows and reanalyses, the best network's and
    last network's weights."""
    state = json.loads((folder / "state.json").read_text())
    state.pop("wall_seconds")
    metrics = [without(json.loads(line), TIMINGS.__contains__)
               for line in (folder / "metrics.jsonl").read_text().splitlines()]
    rows = {i: read_samples(ReplayBuffer.path(folder, i))
            for i in state["replay"]["iterations"]}
    reanalyses = {i: read_reanalysis(ReplayBuffer.reanalysis_path(folder, i))
                  for i in state["replay"].get("reanalysed", [])}

    def weights(name):
        return torch.load(folder / name, weights_only=True)["weights"]

    return {"files": sorted(str(p.relative_to(folder)) for p in folder.rglob("*")),
            "state": state, "metrics": metrics, "rows": rows, "reanalyses": reanalyses,
            "best": weights("best.pt"), "last": weights(f"gen_{state['iteration']:04d}.pt"),
            "trained": weights(state["trained"]) if state.get("trained") else {}}


def assert_same(a: dict, b: dict) -> None:
    """Two ``folder_contents`` are equal, array by array and tensor by tensor."""
    assert a["files"] == b["files"]
    assert a["state"] == b["state"]
    assert a["metrics"] == b["metrics"]
    assert a["rows"].keys() == b["rows"].keys()
    for i in a["rows"]:
        for name in Samples.field_names():
            assert np.array_equal(getattr(a["rows"][i], name), getattr(b["rows"][i], name))
    assert a["reanalyses"].keys() == b["reanalyses"].keys()
    for i in a["reanalyses"]:
        for name in ("source", "rows", "policy", "search_value"):
            assert np.array_equal(getattr(a["reanalyses"][i], name),
                                  getattr(b["reanalyses"][i], name))
    for which in ("best", "last", "trained"):
        assert a[which].keys() == b[which].keys()
        for key, tensor in a[which].items():
            assert torch.equal(tensor, b[which][key]), (which, key)
