"""The learning loop's pieces one at a time: the replay window, held-out games, the
learning-rate schedule, gating, the Elo chain, resignation, playout caps, exploration that
does not bias targets; and the commit point, by crashing at every write and resuming."""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch
from evaluators import PerfectTicTacToe
from tiny_runs import TINY, assert_same, folder_contents, start_selfplay_run

from zeroplay.games import STATE_SIZE, TICTACTOE
from zeroplay.learn import run as run_module
from zeroplay.learn.config import (
    GatingConfig,
    SelfPlayConfig,
    TrainingConfig,
    to_toml,
)
from zeroplay.learn.replay import ReplayBuffer, read_samples, window_size
from zeroplay.learn.run import Run, chained_elo, promotes
from zeroplay.learn.samples import Samples
from zeroplay.learn.selfplay import play_games
from zeroplay.learn.training import learning_rate
from zeroplay.net.network import NetworkConfig, NetworkEvaluator, PolicyValueNet
from zeroplay.play.arena import match_result
from zeroplay.play.perfect import solve_all
from zeroplay.search.searcher import Searcher


def fake_samples(rows: int, games: int = 1) -> Samples:
    n = rows
    return Samples(planes=np.zeros((n, 2, 3, 3), np.float32), legal=np.ones((n, 9), np.bool_),
                   policy=np.full((n, 9), 1 / 9, np.float32), value=np.zeros(n, np.float32),
                   ply=np.zeros(n, np.int16), search_value=np.zeros(n, np.float32),
                   game=(np.arange(n) * games // n).astype(np.int32),
                   state=np.zeros((n, STATE_SIZE), np.int64),
                   end_ply=np.full(n, 9, np.int16))


# ---- the replay buffer -----------------------------------------------------------------


def test_window_follows_katagos_rule():
    assert window_size(500, 1000, 0.75, 0.4) == 500  # everything, up to c
    assert window_size(1000, 1000, 0.75, 0.4) == 1000
    # c (1 + 0.4 ((N/c)^0.75 - 1) / 0.75), worked by hand for N = 16c: 16^0.75 = 8
    assert window_size(16_000, 1000, 0.75, 0.4) == int(1000 * (1 + 0.4 * 7 / 0.75))
    sizes = [window_size(n, 1000, 0.75, 0.4) for n in range(1000, 100_000, 1000)]
    assert all(b >= a for a, b in itertools.pairwise(sizes))  # grows...
    assert sizes[-1] < 99_000 / 4  # ...far more slowly than the data


def test_whole_iterations_leave_oldest_first():
    buffer = ReplayBuffer(min_positions=250, exponent=0.75, scale=0.4)
    for iteration in range(1, 7):
        buffer.add(iteration, fake_samples(100))
        window = buffer.window()
        sizes = [len(p) for p in buffer.parts]
        # the kept iterations fill the window; without the oldest they would not
        assert sum(sizes) >= min(window, 100 * iteration)
        assert sum(sizes[1:]) < window
    # 600 seen: window 250 (1 + 0.4 (2.4^0.75 - 1) / 0.75) = 373; 300 would fall short
    assert buffer.window() == 373 and buffer.iterations == [3, 4, 5, 6]
    assert buffer.positions_seen == 600
    capped = ReplayBuffer(min_positions=10_000, max_iterations=2)
    for iteration in range(1, 5):
        capped.add(iteration, fake_samples(100))
    assert capped.iterations == [3, 4]


def test_held_out_games_are_whole_and_never_trained_on():
    buffer = ReplayBuffer(min_positions=10_000, held_out_every=4)
    samples = fake_samples(80, games=8)
    samples.value[:] = np.arange(80)  # tell rows apart
    buffer.add(1, samples)
    held = buffer.held_out
    assert set(held.game.tolist()) == {3, 7}  # games 3 and 7 of 0..7, every row of them
    assert len(held) == 20
    assert not set(held.value.tolist()) & set(buffer.training.value.tolist())
    assert len(buffer.training) + len(held) == 80


# ---- schedule, gating, Elo ----------------------------------------------------------------


def test_learning_rate_schedule():
    cfg = TrainingConfig(learning_rate=1e-2, learning_rate_decay=0.5, min_learning_rate=1e-3)
    assert [learning_rate(cfg, i) for i in range(5)] == [1e-2, 5e-3, 2.5e-3, 1.25e-3, 1e-3]
    assert learning_rate(cfg, 50) == 1e-3  # the floor
    cosine = replace(cfg, cosine_iterations=5)  # 1e-2 at iteration 1, 1e-3 at 5 and after
    assert [learning_rate(cosine, i) for i in (1, 3, 5, 9)] == pytest.approx(
        [1e-2, 5.5e-3, 1e-3, 1e-3])
    assert learning_rate(cosine, 2) == pytest.approx(1e-3 + 9e-3 * (1 + math.sqrt(0.5)) / 2)


def test_gating_promotes_at_the_threshold_and_keeps_below():
    gate = GatingConfig(threshold=0.55)
    assert promotes(match_result(11, 0, 9), gate)  # 0.55
    assert not promotes(match_result(10, 1, 9), gate)  # 0.525
    assert not promotes(None, gate)
    assert promotes(match_result(0, 0, 20), replace(gate, always_promote=True))
    assert promotes(None, replace(gate, always_promote=True))


def test_elo_chains_from_the_best_generation():
    elo = {"0": 0.0, "3": 120.0}
    win = match_result(15, 0, 5)  # 0.75: +191 Elo
    assert chained_elo(elo, 4, 3, win) == pytest.approx(120 + 400 * math.log10(3))
    assert chained_elo(elo, 4, 0, win) == pytest.approx(400 * math.log10(3))
    assert chained_elo(elo, 4, 3, None) is None
    perfect = match_result(20, 0, 0)  # no finite Elo: half a game short of perfect
    assert chained_elo(elo, 4, 3, perfect) == pytest.approx(120 + 400 * math.log10(39))


# ---- self-play targets --------------------------------------------------------------------


def games_of(samples: Samples) -> list[np.ndarray]:
    return [np.flatnonzero(samples.game == g) for g in np.unique(samples.game)]


def test_false_resignations_are_counted_in_games_that_play_on():
    cfg = SelfPlayConfig(games_per_iteration=48, simulations=24, temperature_moves=9,
                         resign_threshold=-0.9, no_resign_fraction=1.0)
    samples, stats = play_games(TICTACTOE, PerfectTicTacToe(), cfg, seed=3)
    would, false = 0, 0  # recounted from the samples: the first position below threshold
    for rows in games_of(samples):
        low = rows[samples.search_value[rows] < -0.9]
        if len(low):
            would += 1
            false += samples.value[low[0]] != -1.0  # that side did not lose after all
    assert stats.resignations == 0
    assert stats.would_resign == would > 0
    assert stats.false_resignations == false


def test_resigned_games_end_at_the_resignation_as_losses():
    cfg = SelfPlayConfig(games_per_iteration=48, simulations=24, temperature_moves=9,
                         resign_threshold=-0.9, no_resign_fraction=0.0)
    samples, stats = play_games(TICTACTOE, PerfectTicTacToe(), cfg, seed=3)
    resigned = 0
    for rows in games_of(samples):
        low = rows[samples.search_value[rows] < -0.9]
        if len(low):
            resigned += 1
            assert low[0] == rows[-1] and samples.value[rows[-1]] == -1.0
    assert stats.resignations == resigned > 0


def test_playout_caps_record_only_full_searches_and_noise_only_them(monkeypatch):
    calls = []
    original = Searcher.search

    def spy(self, slots, simulations=None, add_noise=False, **rest):
        calls.append((np.array(simulations), np.array(add_noise)))
        return original(self, slots, simulations, add_noise, **rest)

    monkeypatch.setattr(Searcher, "search", spy)
    cfg = SelfPlayConfig(games_per_iteration=16, simulations=24, cheap_simulations=4,
                         full_search_fraction=0.25)
    net = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=1, channels=8, value_hidden=8))
    samples, stats = play_games(TICTACTOE, NetworkEvaluator(net), cfg, seed=0)
    sims = np.concatenate([c[0] for c in calls])
    noise = np.concatenate([np.broadcast_to(c[1], c[0].shape) for c in calls])
    assert set(sims.tolist()) == {4, 24}
    assert np.array_equal(noise, sims == 24)  # noise at the full searches, only there
    assert stats.positions == len(samples) == (sims == 24).sum()
    assert stats.moves == len(sims) and 0.15 < stats.positions / stats.moves < 0.35


class PeakedPriors:
    """Prior 0.96 on the lowest legal move, value 0: only noise sends visits elsewhere."""

    compiled_kind = None
    needs_planes = False

    def evaluate(self, game, planes, legal, states):
        priors = legal * (0.04 / np.maximum(1, legal.sum(axis=1, keepdims=True) - 1))
        first = legal.argmax(axis=1)
        priors[np.arange(len(legal)), first] = 0.96
        return priors.astype(np.float32), np.zeros(len(legal), dtype=np.float32)


def test_root_noise_reaches_the_policy_target_on_reused_trees(monkeypatch):
    # A noised search must be the search the noise asked for: the same targets as searches
    # that never keep a tree (where noise is mixed in before the first simulation), not a
    # kept root's visits with a few noised simulations on top.
    import zeroplay.learn.selfplay as selfplay

    cfg = SelfPlayConfig(games_per_iteration=12, simulations=64, dirichlet_epsilon=0.5,
                         temperature_moves=4)
    reused, _ = play_games(TICTACTOE, PeakedPriors(), cfg, seed=4)
    config = selfplay.search_config(cfg)
    assert config.reuse_tree
    monkeypatch.setattr(selfplay, "search_config",
                        lambda c: replace(config, reuse_tree=False))
    fresh, _ = play_games(TICTACTOE, PeakedPriors(), cfg, seed=4)
    assert len(reused) == len(fresh) and np.array_equal(reused.policy, fresh.policy)
    assert (reused.ply > 0).sum() > 50  # most of them on what would have been kept trees


def test_positions_before_a_random_move_learn_their_search_value():
    cfg = SelfPlayConfig(games_per_iteration=24, simulations=16, random_move_fraction=0.3)
    net = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=1, channels=8, value_hidden=8))
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), cfg, seed=0)
    from_search = samples.value == samples.search_value
    outcome = np.isin(samples.value, (-1.0, 0.0, 1.0))
    assert outcome.sum() > len(samples) / 3  # games do end in outcomes
    checked = 0
    for rows in games_of(samples):
        # A prefix of the game learns its search values, the rest the outcome.
        flags = from_search[rows] & ~outcome[rows]
        if flags.any():
            last = np.flatnonzero(flags)[-1]
            assert np.all(from_search[rows][: last + 1])
            assert np.all(outcome[rows][last + 1:])
            checked += 1
    assert checked >= 5



def test_random_openings_start_games_at_many_plies_none_recorded_or_over():
    from zeroplay.games.base import PLY
    from zeroplay.learn.selfplay import random_opening

    rng = np.random.default_rng(0)
    for plies in range(9):
        state = random_opening(TICTACTOE, plies, rng)
        assert not TICTACTOE.is_terminal(state)
        assert int(state[PLY]) <= plies
    cfg = SelfPlayConfig(games_per_iteration=60, simulations=8, random_opening_moves=4,
                         temperature_moves=0)
    samples, _ = play_games(TICTACTOE, PerfectTicTacToe(), cfg, seed=1)
    first_plies = [int(samples.ply[rows].min()) for rows in games_of(samples)]
    # Every start from 0 to 4 random moves occurs, nothing before a game's start is
    # recorded, and every move from there on is (consecutive plies).
    assert set(first_plies) == {0, 1, 2, 3, 4}
    for rows in games_of(samples):
        assert np.array_equal(np.diff(samples.ply[rows]), np.ones(len(rows) - 1))
    plain, _ = play_games(TICTACTOE, PerfectTicTacToe(), replace(cfg, random_opening_moves=0),
                          seed=1)
    assert set(int(plain.ply[rows].min()) for rows in games_of(plain)) == {0}

# ---- the commit point ---------------------------------------------------------------------

WRITE_POINTS = ["saving:checkpoint", "saving:optimizer", "saving:samples", "saving:metrics",
                "saving:state", "saving:best", "saving:cleanup"]
@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict:
    """The uninterrupted run's folder after iterations 2 and 3."""
    folder = tmp_path_factory.mktemp("whole") / "run"
    run = start_selfplay_run(folder)
    run.run(2)
    after_two = folder_contents(folder)
    run.run(3)
    return {2: after_two, 3: folder_contents(folder), "threads": torch.get_num_threads()}


@pytest.mark.parametrize("point", WRITE_POINTS)
def test_a_crash_at_any_write_resumes_to_the_same_folder(tmp_path, crash_at, point,
                                                         uninterrupted):
    folder = tmp_path / "run"
    crash_at(point, 2, lambda: start_selfplay_run(folder).run(3))
    committed = json.loads((folder / "state.json").read_text())["iteration"]
    assert committed == (2 if point in ("saving:best", "saving:cleanup") else 1)
    resumed = Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True,
                       precision="float32")
    resumed.run(2)
    assert_same(folder_contents(folder), uninterrupted[2])
    resumed.run(3)
    assert_same(folder_contents(folder), uninterrupted[3])


AVERAGED = replace(TINY, training=replace(TINY.training, weight_average=0.9))


@pytest.fixture(scope="module")
def uninterrupted_averaged(tmp_path_factory) -> dict:
    """The uninterrupted run with weight averaging, after iterations 2 and 3."""
    folder = tmp_path_factory.mktemp("averaged") / "run"
    run = start_selfplay_run(folder, AVERAGED)
    run.run(2)
    after_two = folder_contents(folder)
    run.run(3)
    return {2: after_two, 3: folder_contents(folder)}


@pytest.mark.parametrize("point", ["saving:trained", "saving:optimizer", "saving:state",
                                   "saving:cleanup"])
def test_an_averaged_run_crashed_at_a_write_resumes_to_the_same_folder(
        tmp_path, crash_at, point, uninterrupted_averaged):
    """The trained weights are committed beside their average: a resumed run trains on from
    them, as the uninterrupted one did."""
    folder = tmp_path / "run"
    crash_at(point, 2, lambda: start_selfplay_run(folder, AVERAGED).run(3))
    resumed = Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True,
                       precision="float32")
    resumed.run(3)
    after = folder_contents(folder)
    assert_same(after, uninterrupted_averaged[3])
    assert after["state"]["trained"] == "trained_0003.pt"
    assert [p for p in after["files"] if p.startswith("trained_")] == ["trained_0003.pt"]


def test_kill_9_mid_save_then_resume_matches_an_uninterrupted_run(tmp_path, uninterrupted):
    """A real process dying (os._exit, as under kill -9) between the sample file and the
    state: the resumed command-line run ends as the uninterrupted one did."""
    config = tmp_path / "tiny.toml"
    config.write_text(to_toml(TINY))
    folder = tmp_path / "run"
    command = [sys.executable, "-m", "zeroplay.cli.main", "selfplay", "--game", "tictactoe",
               "--run", str(folder), "--config", str(config), "--quiet",
               "--precision", "float32", "--device", "cpu"]
    # The same thread count as the in-process runs: float sums depend on it.
    env = {**os.environ, "OMP_NUM_THREADS": str(uninterrupted["threads"])}
    killed = subprocess.run(command, capture_output=True, text=True, timeout=300,
                            env={**env, run_module.CRASH_AT_ENV: "saving:metrics:2"})
    assert killed.returncode == 137
    assert (folder / "samples" / "0002.npz").exists()  # written, never committed
    assert json.loads((folder / "state.json").read_text())["iteration"] == 1
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env)
    assert resumed.returncode == 0, resumed.stderr
    assert_same(folder_contents(folder), uninterrupted[3])


def test_proven_roots_teach_only_the_moves_that_keep_the_result():
    values_by_planes = {TICTACTOE.encode(p.state).tobytes(): p.action_values
                        for p in solve_all(TICTACTOE)}

    def mass_on_worse_moves(proven_targets: bool) -> tuple[float, int]:
        cfg = SelfPlayConfig(games_per_iteration=64, simulations=48, temperature_moves=9,
                             proven_targets=proven_targets)
        torch.manual_seed(5)  # the same network whatever ran before
        net = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=1, channels=8, value_hidden=8))
        # float32 whatever the CPU: the automatic choice (bfloat16 with AMX) plays other games
        samples, _ = play_games(TICTACTOE, NetworkEvaluator(net, precision="float32"), cfg,
                                seed=5)
        mass, proven = 0.0, 0
        for planes, legal, policy, value in zip(samples.planes, samples.legal, samples.policy,
                                                samples.search_value, strict=True):
            if value not in (-1.0, 0.0, 1.0):
                continue  # not proven (a proven root's value is exact)
            action_values = values_by_planes[planes.tobytes()]
            if value != action_values[legal].max() or value < 0:
                continue  # a 0 that is only a mean, or a lost root (every move loses)
            mass += policy[legal & (action_values < value)].sum()
            proven += 1
        return mass, proven

    exact, proven = mass_on_worse_moves(True)
    visits, _ = mass_on_worse_moves(False)
    assert proven > 150  # 191 here; enough proven roots for the next line to mean something
    assert exact == 0.0 and visits > 1.0


def test_a_run_folder_of_the_old_layout_resumes_and_is_converted(tmp_path):
    folder = tmp_path / "run"
    start_selfplay_run(folder).run(1)
    # Rewrite it as the loop before versioned files left it: one replay.npz with a
    # generation column, optimizer.pt, a state.json naming neither.
    samples = read_samples(folder / "samples" / "0001.npz")
    np.savez(folder / "replay.npz", generation=np.ones(len(samples), dtype=np.int32),
             **{name: getattr(samples, name) for name in Samples.field_names() if name != "game"})
    (folder / "optimizer_0001.pt").rename(folder / "optimizer.pt")
    (folder / "samples" / "0001.npz").unlink()
    state = json.loads((folder / "state.json").read_text())
    for key in ("optimizer", "replay", "wall_seconds"):
        del state[key]
    (folder / "state.json").write_text(json.dumps(state))
    resumed = Run.open(folder, "tictactoe", None, torch.device("cpu"), quiet=True,
                       precision="float32")
    assert resumed.buffer.iterations == [1] and len(resumed.buffer) == len(samples)
    resumed.run(2)
    state = json.loads((folder / "state.json").read_text())
    assert state["replay"]["iterations"] == [1, 2] and state["optimizer"] == "optimizer_0002.pt"
    assert not (folder / "replay.npz").exists() and not (folder / "optimizer.pt").exists()
    assert np.array_equal(read_samples(folder / "samples" / "0001.npz").value, samples.value)
