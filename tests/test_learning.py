"""The learning loop: network, training, checkpoints, run folders (tiny configurations)."""

from __future__ import annotations

import json
import os
import pickle
import re
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import tiny_runs
import torch

from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.learn.config import (
    EvaluationConfig,
    TrainingConfig,
    from_toml,
    to_toml,
)
from zeroplay.learn.replay import ReplayBuffer, read_samples, write_samples
from zeroplay.learn.run import INTERRUPT_AT_ENV
from zeroplay.learn.selfplay import play_games
from zeroplay.learn.training import augment, make_optimizer, train
from zeroplay.net import network
from zeroplay.net.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from zeroplay.net.network import (
    NetworkConfig,
    NetworkEvaluator,
    PolicyValueNet,
    compute_dtype,
    fused_for_inference,
    masked_log_softmax,
    memory_format_for,
)
from zeroplay.util.errors import UserError

# The shared tiny run, with the default replay window, held-out share and ground truth.
TINY = replace(tiny_runs.TINY, iterations=2,
               training=TrainingConfig(batch_size=32, steps_per_iteration=5),
               evaluation=EvaluationConfig())


def _default_sigint() -> None:
    # A suite started in the background (nohup, `&` without job control) hands SIGINT down
    # ignored, and Python then never raises KeyboardInterrupt: the interruption tests need
    # the terminal's behaviour.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def zeroplay(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args], capture_output=True,
                          text=True, timeout=300, preexec_fn=_default_sigint, **kwargs)


def test_network_shapes_and_masking():
    net = PolicyValueNet(CONNECT4, TINY.network)
    state, _ = CONNECT4.play_sequence("111111")
    priors, value = NetworkEvaluator(net).policy_value(CONNECT4, state)
    assert priors.shape == (7,) and priors[0] == 0.0  # column 1 is full
    assert abs(priors.sum() - 1) < 1e-5 and -1 <= value <= 1


def test_selfplay_targets_are_consistent():
    net = PolicyValueNet(TICTACTOE, TINY.network)
    samples, stats = play_games(TICTACTOE, NetworkEvaluator(net), TINY.selfplay, seed=0)
    assert stats.games == 8 and stats.positions == len(samples)
    assert stats.wins_first + stats.draws + stats.wins_second == 8
    assert stats.failed_expansions == 0
    assert np.allclose(samples.policy.sum(axis=1), 1)
    assert not (samples.policy[~samples.legal] > 0).any()  # no visits to illegal moves
    assert set(np.unique(samples.value)) <= {-1.0, 0.0, 1.0}
    # Games are stored one after another, each from ply 0. Along a decided game the outcome
    # alternates in sign (each ply is the other player's view) and the last mover won; a
    # drawn game is 0 throughout.
    starts = np.flatnonzero(samples.ply == 0)
    games = np.split(samples.value, starts[1:])
    assert len(games) == 8 and all(len(g) >= 5 for g in games)  # no win before move 5
    decided = [g for g in games if g[0] != 0]
    assert decided, "every game was drawn: nothing checked the outcome signs"
    for values in decided:
        assert np.all(values[1:] == -values[:-1])
        assert values[-1] == 1.0
    for values in games:
        if values[0] == 0:
            assert np.all(values == 0)


def test_folded_batchnorm_gives_the_same_outputs():
    torch.manual_seed(0)
    net = PolicyValueNet(CONNECT4, NetworkConfig(blocks=2, channels=8, value_hidden=8))
    for module in net.modules():  # running statistics far from the identity
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-1, 1)
            module.running_var.uniform_(0.2, 3)
            module.weight.data.uniform_(0.5, 2)
            module.bias.data.uniform_(-1, 1)
    net.eval()
    x = torch.randn(16, CONNECT4.num_planes, 6, 7)
    fused = fused_for_inference(net)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    with torch.inference_mode():
        (logits, value), (fused_logits, fused_value) = net(x), fused(x)
    assert torch.allclose(logits, fused_logits, atol=1e-4)
    assert torch.allclose(value, fused_value, atol=1e-5)
    assert not torch.allclose(value, torch.zeros_like(value), atol=1e-3)


def test_precision_choice(monkeypatch):
    cpu = torch.device("cpu")
    assert compute_dtype(cpu, "float32") == torch.float32
    assert compute_dtype(cpu, "bfloat16") == torch.bfloat16
    monkeypatch.setattr(network, "_cpu_has_amx", lambda: False)
    assert compute_dtype(cpu) == torch.float32  # emulated bfloat16 would be slower
    monkeypatch.setattr(network, "_cpu_has_amx", lambda: True)
    assert compute_dtype(cpu) == torch.bfloat16
    with pytest.raises(UserError, match="expected one of auto, float32, bfloat16"):
        compute_dtype(cpu, "float16")


def test_channels_last_on_a_cpu_gives_the_default_layouts_results():
    cpu, gpu = torch.device("cpu"), torch.device("cuda")
    assert memory_format_for(torch.float32, cpu) == torch.channels_last
    assert memory_format_for(torch.bfloat16, gpu) == torch.channels_last
    assert memory_format_for(torch.float32, gpu) == torch.contiguous_format
    torch.manual_seed(4)
    net = PolicyValueNet(CONNECT4, NetworkConfig(blocks=2, channels=16, value_hidden=16)).eval()
    planes = torch.randint(0, 2, (8, CONNECT4.num_planes, 6, 7)).float()
    legal = torch.ones(8, CONNECT4.num_actions, dtype=torch.bool)
    evaluator = NetworkEvaluator(net, precision="float32")
    assert evaluator.memory_format == torch.channels_last
    priors, values = evaluator.evaluate(CONNECT4, planes.numpy(), legal.numpy(), None)
    with torch.inference_mode():
        logits, expected_values = net(planes)  # the unfused network, default layout
    expected = masked_log_softmax(logits, legal).exp().numpy()
    assert np.allclose(priors, expected, atol=1e-5)
    assert np.allclose(values, expected_values.numpy(), atol=1e-5)
    assert not np.allclose(priors, 1 / CONNECT4.num_actions, atol=1e-3)


def test_a_run_warns_only_where_the_automatic_choice_left_a_cpu_in_float32():
    from zeroplay.cli.selfplay import precision_note

    cpu, gpu = torch.device("cpu"), torch.device("cuda")
    note = precision_note(cpu, torch.float32, "auto")
    assert "no AMX" in note
    # The section it points to exists (it once named a README section that had moved).
    document, section = re.search(r"(\S+\.md), '([^']+)'", note).groups()
    root = Path(__file__).resolve().parents[1]
    assert f"\n## {section}\n" in (root / document).read_text()
    assert precision_note(cpu, torch.bfloat16, "auto") is None  # AMX
    assert precision_note(cpu, torch.float32, "float32") is None  # asked for
    assert precision_note(gpu, torch.float32, "auto") is None  # a GPU's own reasons


def test_the_start_line_counts_actors_in_the_singular_and_plural():
    from zeroplay.cli.selfplay import actors_phrase
    from zeroplay.learn.actors import ActorSettings

    assert actors_phrase(ActorSettings()) == ""  # in-process
    assert "on 1 actor process (" in actors_phrase(ActorSettings(workers=1))
    assert "on 2 actor processes (" in actors_phrase(ActorSettings(workers=2))
    assert "on 1 Ray actor (a local Ray" in actors_phrase(ActorSettings(workers=1, ray=""))
    assert "on 3 Ray actors (ray://head" in actors_phrase(ActorSettings(workers=3, ray="ray://head"))
    assert "on one Ray actor per CPU" in actors_phrase(ActorSettings(ray=""))


def test_bfloat16_evaluator_agrees_with_float32():
    torch.manual_seed(3)
    net = PolicyValueNet(CONNECT4, NetworkConfig(blocks=2, channels=16, value_hidden=16))
    for module in net.modules():  # weights that give values and priors far from uniform
        if isinstance(module, torch.nn.Linear):
            module.weight.data.mul_(4)
    rng = np.random.default_rng(0)
    states = [CONNECT4.initial_state()]
    for _ in range(40):  # the non-terminal positions of a random game
        legal_moves = np.flatnonzero(CONNECT4.legal_mask(states[-1]))
        child = CONNECT4.apply(states[-1], rng.choice(legal_moves))
        if CONNECT4.is_terminal(child):
            break
        states.append(child)
    states = np.stack(states)
    planes = np.stack([CONNECT4.encode(s) for s in states])
    legal = np.stack([CONNECT4.legal_mask(s) for s in states])
    results = {}
    for precision in ("float32", "bfloat16"):
        evaluator = NetworkEvaluator(net, precision=precision)
        assert evaluator.dtype == getattr(torch, precision)
        results[precision] = evaluator.evaluate(CONNECT4, planes, legal, states)
    (priors32, values32), (priors16, values16) = results["float32"], results["bfloat16"]
    assert priors16.dtype == np.float32 and values16.dtype == np.float32
    assert np.all(priors16[~legal] == 0)
    assert np.allclose(priors16.sum(axis=1), 1, atol=1e-5)
    # bfloat16 keeps 8 significant bits: measured here 4e-4 (priors) and 3e-3 (values)
    assert np.abs(priors16 - priors32).max() < 0.005
    assert np.abs(values16 - values32).max() < 0.01
    # ...small beside how much the outputs vary between positions: a real comparison
    assert np.ptp(values32) > 0.05 and np.ptp(priors32) > 0.05
    assert not np.array_equal(values16, values32)  # and bfloat16 really ran


def test_search_values_are_recorded_and_proven_wins_are_exact():
    net = PolicyValueNet(TICTACTOE, TINY.network)
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), TINY.selfplay, seed=2)
    assert np.all(np.abs(samples.search_value) <= 1)
    starts = np.flatnonzero(samples.ply == 0)
    ends = np.append(starts[1:], len(samples)) - 1
    decided = [end for end in ends if samples.value[end] != 0]
    assert decided  # the winner's last position: one child wins at once, so it is proven
    assert all(samples.search_value[end] == 1.0 for end in decided)
    assert not np.all(samples.search_value == samples.value)


@pytest.mark.parametrize("weight, sign", [(0.0, 1), (1.0, -1)])
def test_value_target_mixes_outcome_and_search_value(weight, sign):
    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, TINY.network)
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), TINY.selfplay, seed=1)
    samples.value[:] = 1.0  # outcomes and search values disagree everywhere
    samples.search_value[:] = -1.0
    cfg = TrainingConfig(batch_size=len(samples), steps_per_iteration=60, learning_rate=1e-2,
                         augment=False, value_target_search_weight=weight)
    train(net, make_optimizer(net, cfg), TICTACTOE, samples, cfg, 0, np.random.default_rng(0))
    with torch.inference_mode():
        _, values = net(torch.from_numpy(samples.planes))
    assert sign * values.mean().item() > 0.5


def test_sample_files_and_legacy_buffers_load(tmp_path):
    net = PolicyValueNet(TICTACTOE, TINY.network)
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), TINY.selfplay, seed=0)
    write_samples(tmp_path / "new.npz", samples)
    loaded = read_samples(tmp_path / "new.npz")
    for name in samples.field_names():
        assert np.array_equal(getattr(loaded, name), getattr(samples, name)), name
    # The one-file buffer of earlier runs, with and without search values: split into
    # its iterations by the generation column.
    generation = np.where(np.arange(len(samples)) < 10, 1, 2).astype(np.int32)
    old = {"planes": samples.planes, "legal": samples.legal, "policy": samples.policy,
           "value": samples.value, "ply": samples.ply, "generation": generation}
    for name, extra in (("old.npz", {}), ("older.npz", {"search_value": samples.search_value})):
        np.savez(tmp_path / name, **old, **extra)
        buffer = ReplayBuffer(10_000)
        buffer.load_legacy(tmp_path / name)
        assert buffer.iterations == [1, 2] and len(buffer) == len(samples)
        assert np.array_equal(buffer.training.value, samples.value)
        expected = samples.search_value if extra else samples.value
        assert np.array_equal(buffer.training.search_value, expected)


def committed_buffer(run: Path) -> tuple[list[int], int]:
    """The iterations and rows of the replay buffer that the run's state.json names."""
    replay = json.loads((run / "state.json").read_text())["replay"]
    rows = sum(len(read_samples(run / "samples" / f"{i:04d}.npz").value)
               for i in replay["iterations"])
    return replay["iterations"], rows


@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16], ids=str)
def test_training_fits_a_fixed_small_batch(dtype):
    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, TINY.network)
    samples, _ = play_games(TICTACTOE, NetworkEvaluator(net), TINY.selfplay, seed=1)
    cfg = TrainingConfig(batch_size=len(samples), steps_per_iteration=1, learning_rate=1e-2,
                         augment=False)
    optimizer = make_optimizer(net, cfg)
    rng = np.random.default_rng(0)
    first = train(net, optimizer, TICTACTOE, samples, cfg, 0, rng, dtype=dtype)
    for _ in range(150):
        last = train(net, optimizer, TICTACTOE, samples, cfg, 0, rng, dtype=dtype)
    assert all(p.dtype == torch.float32 for p in net.parameters())  # autocast: fp32 weights
    assert last.value_loss < 0.5 * first.value_loss
    assert last.policy_loss < first.policy_loss - 0.3


def test_the_fused_optimizer_takes_the_unfused_steps():
    # The fused AdamW is a speed change only: 20 steps from one start agree with the
    # per-parameter loop's, weight decay included.
    cfg = TrainingConfig(learning_rate=1e-2, weight_decay=0.1)
    torch.manual_seed(0)
    fused_net = PolicyValueNet(TICTACTOE, TINY.network)
    loop_net = PolicyValueNet(TICTACTOE, TINY.network)
    loop_net.load_state_dict(fused_net.state_dict())
    start = {name: p.detach().clone() for name, p in fused_net.named_parameters()}
    fused = make_optimizer(fused_net, cfg)
    loop = torch.optim.AdamW(loop_net.parameters(), lr=cfg.learning_rate,
                             weight_decay=cfg.weight_decay, foreach=False)
    assert fused.defaults["fused"]
    x = torch.randn(32, TICTACTOE.num_planes, *TICTACTOE.board_shape)
    for net, optimizer in ((fused_net, fused), (loop_net, loop)):
        for _ in range(20):
            logits, value = net(x)
            optimizer.zero_grad()
            (logits.square().mean() + (value - 0.5).square().mean()).backward()
            optimizer.step()
    for a, b in zip(fused_net.parameters(), loop_net.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-5)
    assert any(not torch.allclose(a, start[name]) for name, a in
               fused_net.named_parameters())  # the steps moved the weights


@pytest.mark.parametrize("game", [TICTACTOE, CONNECT4], ids=lambda g: g.name)
def test_augmentation_maps_positions_and_policies_together(game):
    rng = np.random.default_rng(0)
    positions = []
    for _ in range(40):
        state = game.initial_state()
        for _ in range(int(rng.integers(0, 5))):
            state = game.apply(state, int(rng.choice(game.legal_actions(state))))
        positions.append(state)
    planes = np.stack([game.encode(s) for s in positions])
    legal = np.stack([game.legal_mask(s) for s in positions])
    # A policy that is one-hot on the first legal move's child, checkable on the boards.
    policy = np.zeros_like(legal, dtype=np.float32)
    chosen = [int(np.flatnonzero(row)[0]) for row in legal]
    policy[np.arange(len(positions)), chosen] = 1.0
    out_planes, out_legal, out_policy, applied = augment(game, planes, legal, policy, rng)
    assert len(set(applied.tolist())) == len(game.symmetries)  # every symmetry was drawn
    cols = game.board_shape[1]
    for i, state in enumerate(positions):
        symmetry = game.symmetries[applied[i]]
        # Planes and per-action arrays under the one symmetry the augmentation reports.
        assert np.array_equal(out_planes[i], game.transform_planes(planes[i], symmetry))
        assert np.array_equal(out_legal[i], game.transform_policy(legal[i], symmetry))
        assert np.array_equal(out_policy[i], game.transform_policy(policy[i], symmetry))
        # The move the transformed policy names must be the stone the transformed child
        # gained: the child's opponent plane (the mover's stones) minus the mover's plane.
        image_action = int(np.argmax(out_policy[i]))
        child = game.apply(state, chosen[i])
        child_planes = game.transform_planes(game.encode(child), symmetry)
        gained = child_planes[1] - out_planes[i][0]
        assert gained.sum() == 1 and gained.min() == 0
        cell = int(np.flatnonzero(gained.ravel())[0])
        # A Connect Four move is its column; a tic-tac-toe move is its cell.
        assert image_action == (cell % cols if game.name == "connect4" else cell)
        assert out_legal[i, image_action]


def test_checkpoint_round_trip(tmp_path):
    net = PolicyValueNet(CONNECT4, TINY.network)
    path = tmp_path / "c4.pt"
    save_checkpoint(path, net, generation=3, step=42)
    loaded, meta = load_checkpoint(path, CONNECT4)
    assert meta["generation"] == 3 and meta["training_step"] == 42
    assert meta["game"] == "connect4" and meta["network"]["channels"] == 8
    x = torch.from_numpy(CONNECT4.encode(CONNECT4.initial_state())[None])
    net.eval()
    with torch.no_grad():
        assert torch.allclose(net(x)[0], loaded(x)[0])


class RunsCode:
    """Unpickling this calls os.system, which must never happen."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_bad_checkpoints_fail_in_one_line_and_run_nothing(tmp_path):
    net = PolicyValueNet(TICTACTOE, TINY.network)
    good = tmp_path / "ttt.pt"
    save_checkpoint(good, net, 0, 0)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    not_checkpoint = tmp_path / "notes.pt"
    not_checkpoint.write_text("hello")
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    with open(evil, "wb") as handle:
        pickle.dump({"format": "zeroplay-checkpoint-1", "x": RunsCode(marker)}, handle)
    torch_evil = tmp_path / "evil_torch.pt"
    torch.save({"format": "zeroplay-checkpoint-1", "x": RunsCode(marker)}, torch_evil)
    for path in (truncated, not_checkpoint, evil, torch_evil):
        with pytest.raises(CheckpointError):
            load_checkpoint(path, TICTACTOE)
    with pytest.raises(CheckpointError, match="tictactoe checkpoint, not for connect4"):
        load_checkpoint(good, CONNECT4)
    for path, game in ((truncated, "tictactoe"), (evil, "tictactoe"),
                       (torch_evil, "tictactoe"), (good, "connect4")):
        result = zeroplay("analyze", "--game", game, "--agent", str(path), input="\n")
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
        assert "Traceback" not in result.stderr
    assert not marker.exists()


def test_config_toml_round_trip_and_errors(tmp_path):
    assert from_toml(to_toml(TINY), "tictactoe") == TINY
    with pytest.raises(ValueError, match="unknown setting"):
        from_toml("[training]\nbatchsize = 3\n", "tictactoe")
    with pytest.raises(ValueError, match="expected int"):
        from_toml("[training]\nbatch_size = 'x'\n", "tictactoe")


def _write_tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(to_toml(TINY))
    return path


def test_run_writes_every_artifact_and_resumes(tmp_path):
    run = tmp_path / "run"
    config = _write_tiny(tmp_path)
    first = zeroplay("selfplay", "--game", "tictactoe", "--run", str(run), "--config",
                     str(config), "--iterations", "1", "--quiet")
    assert first.returncode == 0, first.stderr
    for name in ("config.toml", "gen_0000.pt", "gen_0001.pt", "best.pt", "optimizer_0001.pt",
                 "samples/0001.npz", "metrics.jsonl", "state.json"):
        assert (run / name).is_file(), name
    state = json.loads((run / "state.json").read_text())
    assert state["iteration"] == 1 and state["optimizer"] == "optimizer_0001.pt"
    _, buffer_after_one = committed_buffer(run)
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [m["iteration"] for m in metrics] == [1]
    for key in ("policy_loss", "value_loss", "policy_entropy", "samples_seen", "elo"):
        assert key in metrics[0]
    stages = metrics[0]["value_loss_by_stage"]
    assert set(stages) <= {"opening", "middle", "end"} and "opening" in stages
    assert metrics[0]["selfplay"]["games_per_second"] > 0
    # The in-loop ground truth is the raw network's eval on all 4,520 positions.
    truth = metrics[0]["ground_truth"]
    evaluated = zeroplay("eval", str(run / "gen_0001.pt"), "--game", "tictactoe", "--sims",
                         "0", "--json")
    overall = json.loads(evaluated.stdout)["overall"]
    assert truth["positions"] == overall["positions"] == 4520
    assert truth["mistakes"] == overall["mistakes"] > 0
    second = zeroplay("selfplay", "--game", "tictactoe", "--run", str(run), "--iterations", "2",
                      "--quiet")
    assert second.returncode == 0, second.stderr
    assert json.loads((run / "state.json").read_text())["iteration"] == 2
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [m["iteration"] for m in metrics] == [1, 2]
    iterations, rows = committed_buffer(run)
    assert iterations == [1, 2]
    assert rows == buffer_after_one + metrics[1]["selfplay"]["positions"]
    assert not (run / "optimizer_0001.pt").exists()  # only the committed optimiser stays
    _, meta = load_checkpoint(run / "gen_0002.pt", TICTACTOE)
    assert meta["generation"] == 2 and meta["training_step"] == 10


@pytest.mark.parametrize(("phase", "done_after"), [("training", 1), ("saving", 2)])
def test_run_interrupted_by_sigint_resumes(tmp_path, phase, done_after):
    """SIGINT at a set point of iteration 2 (sent by the run itself, see INTERRUPT_AT_ENV):
    in training it loses iteration 2; while saving, the save completes before the stop."""
    run = tmp_path / "run"
    config = _write_tiny(tmp_path)
    interrupted = zeroplay("selfplay", "--game", "tictactoe", "--run", str(run), "--config",
                           str(config), "--iterations", "50", "--quiet",
                           env={**os.environ, INTERRUPT_AT_ENV: f"{phase}:2"})
    assert interrupted.returncode == 130, interrupted.stderr
    assert "Traceback" not in interrupted.stderr and "resume" in interrupted.stderr
    state = json.loads((run / "state.json").read_text())
    assert state["iteration"] == done_after
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [m["iteration"] for m in metrics] == list(range(1, done_after + 1))
    iterations, rows = committed_buffer(run)  # the buffer holds what state.json owns
    assert iterations == list(range(1, done_after + 1))
    assert rows == sum(m["selfplay"]["positions"] for m in metrics)
    _, meta = load_checkpoint(run / "best.pt", TICTACTOE)
    assert meta["generation"] == state["best_generation"]
    resumed = zeroplay("selfplay", "--game", "tictactoe", "--run", str(run), "--iterations",
                       "3", "--quiet")
    assert resumed.returncode == 0, resumed.stderr
    metrics = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [m["iteration"] for m in metrics] == [1, 2, 3]


def test_run_refuses_a_folder_that_is_not_a_run(tmp_path):
    (tmp_path / "something.txt").write_text("x")
    result = zeroplay("selfplay", "--game", "tictactoe", "--run", str(tmp_path), "--quiet")
    assert result.returncode == 2 and "holds no run" in result.stderr


def test_checkpoint_agents_in_analyze_and_arena(tmp_path):
    torch.manual_seed(0)
    net = PolicyValueNet(CONNECT4, TINY.network)
    path = tmp_path / "c4.pt"
    save_checkpoint(path, net, 1, 1)
    raw_policy, raw_value = NetworkEvaluator(net).policy_value(
        CONNECT4, CONNECT4.play_sequence("4453")[0])
    searched = zeroplay("analyze", "--game", "connect4", "--agent", str(path), "--sims", "50",
                        input="4453\n")
    record = json.loads(searched.stdout)
    assert sum(record["visits"].values()) == 50
    assert record["network_value"] == pytest.approx(raw_value, abs=1e-3)
    assert record["network_policy"]["1"] == pytest.approx(raw_policy[0], abs=1e-3)
    raw = json.loads(zeroplay("analyze", "--game", "connect4", "--agent", str(path), "--sims",
                              "0", input="4453\n").stdout)
    assert "visits" not in raw
    assert raw["best"] == str(int(np.argmax(raw_policy)) + 1)
    assert raw["value"] == pytest.approx(raw_value, abs=1e-3)
    match = zeroplay("arena", str(path), "random", "--game", "connect4", "--games", "4",
                     "--sims", "8", "--json")
    assert match.returncode == 0, match.stderr
    assert json.loads(match.stdout)["games"] == 4


def test_run_can_start_from_a_checkpoint(tmp_path):
    torch.manual_seed(3)
    start = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=1, channels=4, value_hidden=4))
    init = tmp_path / "start.pt"
    save_checkpoint(init, start, 7, 70)
    run = tmp_path / "run"
    result = zeroplay("selfplay", "--game", "tictactoe", "--run", str(run), "--config",
                      str(_write_tiny(tmp_path)), "--init", str(init), "--iterations", "1",
                      "--quiet")
    assert result.returncode == 0, result.stderr
    gen0, _ = load_checkpoint(run / "gen_0000.pt", TICTACTOE)
    assert gen0.config == start.config  # the checkpoint's architecture, not the config's
    for key, value in start.state_dict().items():
        assert torch.equal(gen0.state_dict()[key], value)
    assert from_toml((run / "config.toml").read_text(), "tictactoe").network == start.config


def test_run_evaluates_against_a_fixed_opponent(tmp_path):
    config = tmp_path / "eval.toml"
    config.write_text(to_toml(replace(
        TINY, evaluation=EvaluationConfig(opponent="random", games=4, simulations=8, every=1))))
    run = tmp_path / "run"
    result = zeroplay("selfplay", "--game", "tictactoe", "--run", str(run), "--config",
                      str(config), "--iterations", "1", "--quiet")
    assert result.returncode == 0, result.stderr
    record = json.loads((run / "metrics.jsonl").read_text())["evaluation"]
    assert record["opponent"] == "random" and record["games"] == 4
    assert record["wins"] + record["draws"] + record["losses"] == 4
    config.write_text(to_toml(replace(TINY, evaluation=EvaluationConfig(opponent="mcts:0"))))
    bad = zeroplay("selfplay", "--game", "tictactoe", "--run", str(tmp_path / "other"),
                   "--config", str(config), "--quiet")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "mcts:0" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_mean_playouts_are_exact_where_one_move_is_left():
    from zeroplay.play.perfect import Solver
    from zeroplay.search.rollout import mean_playouts

    solver = Solver(TICTACTOE)
    rng = np.random.default_rng(0)
    states = []
    while len(states) < 30:  # random positions with exactly one empty cell left
        state = TICTACTOE.initial_state()
        while not TICTACTOE.is_terminal(state) and len(TICTACTOE.legal_actions(state)) > 1:
            state = TICTACTOE.apply(state, int(rng.choice(TICTACTOE.legal_actions(state))))
        if not TICTACTOE.is_terminal(state):
            states.append(state)
    values = mean_playouts(TICTACTOE.game_id, TICTACTOE.num_actions, np.stack(states),
                           np.array([1], dtype=np.uint64), 3)
    assert values.tolist() == [float(solver.value(s)) for s in states]
    assert set(values.tolist()) == {0.0, 1.0}  # the last move wins or draws, never loses


def test_mixed_evaluator_blends_network_and_playouts():
    from zeroplay.search.evaluators import MixedEvaluator

    torch.manual_seed(0)
    net = PolicyValueNet(CONNECT4, TINY.network)
    states = [CONNECT4.play_sequence(m)[0] for m in ("4", "4453", "112233", "7766554")]
    batch = (np.stack([CONNECT4.encode(s) for s in states]),
             np.stack([CONNECT4.legal_mask(s) for s in states]), np.stack(states))
    network = NetworkEvaluator(net)
    priors, values = network.evaluate(CONNECT4, *batch)
    _, rollouts = MixedEvaluator(network, 1.0, rollouts=16, seed=5).evaluate(CONNECT4, *batch)
    mixed_priors, mixed = MixedEvaluator(network, 0.25, rollouts=16, seed=5).evaluate(
        CONNECT4, *batch)
    assert np.array_equal(mixed_priors, priors)  # priors stay the network's
    assert np.allclose(mixed, 0.75 * values + 0.25 * rollouts, atol=1e-6)
    assert not np.allclose(rollouts, values, atol=1e-2)


def test_rollout_weight_reaches_checkpoint_agents(tmp_path):
    from zeroplay.play.agents import make_agent
    from zeroplay.search.evaluators import MixedEvaluator

    net = PolicyValueNet(CONNECT4, TINY.network)
    path = tmp_path / "c4.pt"
    save_checkpoint(path, net, 1, 1)
    default = make_agent(str(path), CONNECT4, simulations=8)
    assert isinstance(default.evaluator, MixedEvaluator)
    assert default.evaluator.rollout_weight == 0.5
    alone = make_agent(str(path), CONNECT4, simulations=8, rollout_weight=0.0)
    assert isinstance(alone.evaluator, NetworkEvaluator)
    bad = zeroplay("analyze", "--game", "connect4", "--agent", str(path),
                   "--rollout-weight", "1.5", input="4\n")
    assert bad.returncode == 2 and "expected a number from 0 to 1" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) <= 2 and "Traceback" not in bad.stderr


def test_the_iteration_line_fits_a_terminal_and_shows_progress():
    from zeroplay.learn.run import summary_line

    record = {
        "iteration": 134, "promoted": False, "best_generation": 131,
        "policy_loss": 1.23456, "value_loss": 0.45678,
        "selfplay": {"positions": 12345, "positions_per_second": 1234.5},
        "arena": {"wins": 12, "draws": 3, "losses": 15},
        "evaluation": {"opponent": "mcts:1000", "score": 0.825},
        "ground_truth": {"mistake_rate": 0.0412},
    }
    line = summary_line(record, 200, elapsed=2 * 3600 + 65, eta=3599)
    assert len(line) <= 120, line
    assert line.startswith("iter 134/200") and "kept 131" in line
    assert "2h01m" in line and "ETA 59m59s" in line and "optimal 95.9%" in line
    ungated = summary_line({**record, "arena": None, "promoted": True}, 200, 60, 60)
    assert "arena" not in ungated and "optimal 95.9%" in ungated


def test_continuous_slots_play_every_game_with_a_bounded_batch():
    net = PolicyValueNet(TICTACTOE, TINY.network)
    cfg = replace(TINY.selfplay, games_per_iteration=11, parallel_games=3)
    samples, stats = play_games(TICTACTOE, NetworkEvaluator(net), cfg, seed=2)
    assert stats.games == 11 and stats.wins_first + stats.draws + stats.wins_second == 11
    starts = np.flatnonzero(samples.ply == 0)
    assert len(starts) == 11  # every game recorded whole, from its first move
    for values in np.split(samples.value, starts[1:]):
        assert np.all(values[1:] == -values[:-1]) or np.all(values == 0)
    assert stats.leaves_evaluated / stats.evaluator_calls <= 3  # never more than the slots
    _, lockstep = play_games(TICTACTOE, NetworkEvaluator(net),
                             replace(cfg, parallel_games=0), seed=2)
    assert lockstep.mean_batch > stats.mean_batch  # 11 games at once, against 3 slots
