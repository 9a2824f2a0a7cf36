"""The policy-gradient family (``zeroplay.pg``): each loss against a hand-computed case,
self-play against the pool, the run folder, and a short run that beats random."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from tiny_runs import TINY_PG, set_flags, start_pg_run, without

from zeroplay.games import TICTACTOE
from zeroplay.games.base import PLY
from zeroplay.net.network import NetworkConfig, PolicyValueNet, masked_log_softmax
from zeroplay.pg import losses
from zeroplay.pg.config import (
    PGConfig,
    PGConfigError,
    apply_settings,
    default_config,
    from_toml,
    parse_assignment,
    to_toml,
    validate,
)
from zeroplay.pg.rollouts import play_against_pool, random_openings, sample_actions

PG_NET = NetworkConfig(**TINY_PG["network"])


def zeroplay(*args: str, env: dict | None = None, timeout: float = 120):

    return subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})


# ---- losses against hand-computed cases ------------------------------------------------------
def test_reinforce_gradient_on_a_two_action_bandit():
    # logits (log 3, 0): pi = (0.75, 0.25). Samples: action 0 with return 2, action 1 with 1.
    # d log pi(0) / d logits = (0.25, -0.25); d log pi(1) / d logits = (-0.75, 0.75).
    # loss = -(2 log pi(0) + 1 log pi(1)) / 2, so its gradient is
    # -(2 (0.25, -0.25) + (-0.75, 0.75)) / 2 = (0.125, -0.125).
    logits = torch.tensor([[math.log(3.0), 0.0]], requires_grad=True)
    log_probs = torch.log_softmax(logits.expand(2, 2), dim=-1)
    taken = log_probs.gather(1, torch.tensor([[0], [1]])).squeeze(1)
    losses.reinforce_loss(taken, torch.tensor([2.0, 1.0])).backward()
    assert torch.allclose(logits.grad, torch.tensor([[0.125, -0.125]]))


def test_reinforce_learns_the_better_arm():
    rng = np.random.default_rng(0)
    logits = torch.zeros(1, 2, requires_grad=True)
    optimizer = torch.optim.SGD([logits], lr=0.5)
    for _ in range(200):
        log_probs = torch.log_softmax(logits.expand(16, 2), dim=-1)
        actions = sample_actions(log_probs.detach().numpy(), rng)
        rewards = torch.from_numpy(np.where(actions == 1, 1.0, 0.2).astype(np.float32))
        taken = log_probs.gather(1, torch.from_numpy(actions)[:, None]).squeeze(1)
        optimizer.zero_grad()
        losses.reinforce_loss(taken, rewards - rewards.mean()).backward()
        optimizer.step()
    assert torch.softmax(logits, -1)[0, 1] > 0.95


@pytest.mark.parametrize("ratio, advantage, clipped", [
    (1.3, 1.0, True),    # above 1 + eps, a good action: no incentive to push further
    (0.7, 1.0, False),   # below 1 - eps, good action: min keeps the unclipped, gradient on
    (0.7, -1.0, True),   # below 1 - eps, a bad action: no incentive to push further
    (1.3, -1.0, False),  # above 1 + eps, bad action: unclipped, the gradient pulls back
    (1.1, 1.0, False),   # inside the interval: the plain ratio
])
def test_ppo_clipping_on_both_sides(ratio, advantage, clipped):
    epsilon = 0.2
    taken = torch.tensor([math.log(ratio)], requires_grad=True)
    old = torch.tensor([0.0])
    loss, fraction = losses.ppo_clip_loss(taken, old, torch.tensor([advantage]), epsilon)
    loss.backward()
    bound = min(max(ratio, 1 - epsilon), 1 + epsilon)
    expected = -min(ratio * advantage, bound * advantage)
    assert loss.item() == pytest.approx(expected)
    # d(-r A)/d log r = -r A where unclipped; 0 where the clip holds.
    assert taken.grad.item() == pytest.approx(0.0 if clipped else -ratio * advantage)
    assert fraction.item() == (1.0 if abs(ratio - 1) > epsilon else 0.0)


def test_gae_on_a_hand_worked_trajectory():
    # gamma 1, lambda 0.5; rewards 0, 0, 1; values 0.5, 0.2, 0.4; the episode ends at t=2:
    # deltas: -0.3 (0 + 0.2 - 0.5), 0.2 (0 + 0.4 - 0.2), 0.6 (1 - 0.4)
    # A_2 = 0.6; A_1 = 0.2 + 0.5 * 0.6 = 0.5; A_0 = -0.3 + 0.5 * 0.5 = -0.05.
    # A second episode of one step: reward -1, value 0.25: A = -1.25 (nothing leaks across).
    rewards = np.array([0.0, 0.0, 1.0, -1.0])
    values = np.array([0.5, 0.2, 0.4, 0.25], dtype=np.float32)
    dones = np.array([False, False, True, True])
    advantages, targets = losses.gae(rewards, values, dones, gamma=1.0, lam=0.5)
    assert np.allclose(advantages, [-0.05, 0.5, 0.6, -1.25])
    assert np.allclose(targets, advantages + values)
    # lambda 1: the Monte Carlo return minus the value; lambda 0: the one-step TD error.
    mc, _ = losses.gae(rewards, values, dones, gamma=1.0, lam=1.0)
    assert np.allclose(mc, losses.discounted_returns(rewards, dones, 1.0) - values)
    td, _ = losses.gae(rewards, values, dones, gamma=1.0, lam=0.0)
    assert np.allclose(td, [-0.3, 0.2, 0.6, -1.25])


def test_discounted_returns_by_hand():
    returns = losses.discounted_returns(np.array([1.0, 1.0, 1.0, 5.0]),
                                        np.array([False, False, True, True]), 0.5)
    assert np.allclose(returns, [1.75, 1.5, 1.0, 5.0])


def _policy_problem(seed: int = 0):
    """A linear softmax policy over random states, with fixed advantages."""
    generator = torch.Generator().manual_seed(seed)
    states = torch.randn(64, 5, generator=generator)
    weights = torch.nn.Parameter(torch.randn(5, 4, generator=generator) * 0.1)
    old_log_probs = torch.log_softmax(states @ weights, -1).detach()
    actions = torch.randint(0, 4, (64,), generator=generator)
    advantages = torch.randn(64, generator=generator)
    old_taken = old_log_probs.gather(1, actions[:, None]).squeeze(1)

    def surrogate():
        taken = torch.log_softmax(states @ weights, -1).gather(1, actions[:, None]).squeeze(1)
        return (torch.exp(taken - old_taken) * advantages).mean()

    def kl():
        return losses.mean_kl(old_log_probs, torch.log_softmax(states @ weights, -1))

    return weights, surrogate, kl


@pytest.mark.parametrize("max_kl", [0.001, 0.01, 0.05])
def test_trpo_step_respects_the_kl_limit(max_kl):
    weights, surrogate, kl = _policy_problem()
    before = surrogate().item()
    step = losses.trpo_step([weights], surrogate, kl, max_kl, cg_iterations=20,
                            damping=0.0)
    assert step["accepted"]
    assert kl().item() <= max_kl
    assert kl().item() > 0.25 * max_kl  # the step uses the room it has, not a tiny one
    assert surrogate().item() > before


def test_conjugate_gradient_solves_a_small_system():
    matrix = torch.tensor([[4.0, 1.0], [1.0, 3.0]])
    b = torch.tensor([1.0, 2.0])
    x = losses.conjugate_gradient(lambda v: matrix @ v, b, iterations=5)
    assert torch.allclose(x, torch.linalg.solve(matrix, b), atol=1e-5)


def test_entropy_and_kl_ignore_masked_actions():
    logits = torch.tensor([[0.0, 0.0, 5.0]])
    legal = torch.tensor([[True, True, False]])
    log_probs = masked_log_softmax(logits, legal)
    assert losses.entropy(log_probs).item() == pytest.approx(math.log(2), abs=1e-6)
    assert losses.mean_kl(log_probs, log_probs).item() == pytest.approx(0.0, abs=1e-7)


def test_sampling_never_picks_a_masked_action():
    rng = np.random.default_rng(1)
    legal = rng.random((2000, 9)) < 0.4
    legal[:, 4] = True
    log_probs = masked_log_softmax(torch.randn(2000, 9), torch.from_numpy(legal)).numpy()
    actions = sample_actions(log_probs, rng)
    assert legal[np.arange(2000), actions].all()
    # and it samples: the share of one action matches its probability
    probs = np.exp(log_probs)
    assert abs((actions == 4).mean() - probs[:, 4].mean()) < 0.03


# ---- self-play against the pool -------------------------------------------------------------
def test_games_against_the_pool_are_recorded_from_the_learner_side():
    torch.manual_seed(0)
    learner = PolicyValueNet(TICTACTOE, PG_NET).eval()
    pool = [PolicyValueNet(TICTACTOE, PG_NET).eval() for _ in range(3)]
    batch, outcomes = play_against_pool(TICTACTOE, learner, pool, 40,
                                        np.random.default_rng(0), opponent_random_moves=0.5)
    assert outcomes.games == 40 and batch.dones.sum() == 40
    assert set(np.unique(batch.rewards[~batch.dones])) == {0.0}
    final = batch.rewards[batch.dones]
    assert (final == 1).sum() == outcomes.wins and (final == -1).sum() == outcomes.losses
    # the learner moves first in even games (even plies) and second in odd ones (odd plies)
    game_of = np.concatenate([[0], np.cumsum(batch.dones)[:-1]])
    assert np.array_equal(batch.ply % 2, game_of % 2)
    assert batch.legal[np.arange(len(batch)), batch.actions].all()
    assert np.allclose(np.exp(batch.log_probs).sum(axis=1), 1.0, atol=1e-5)
    assert (batch.log_probs[~batch.legal] < -1e8).all()


def test_random_openings_are_live_positions_of_up_to_the_given_length():
    states = random_openings(TICTACTOE, 2000, 6, np.random.default_rng(0))
    plies = np.array([int(state[PLY]) for state in states])
    assert not any(TICTACTOE.is_terminal(state) for state in states)
    # uniform lengths 0..6 (2000/7 = 286 each), the rare opening a move would end cut short
    assert np.array_equal(np.unique(plies), np.arange(7))
    assert np.bincount(plies).min() > 220 and abs(plies.mean() - 3.0) < 0.15
    assert len({state.tobytes() for state in states}) > 500


def test_games_from_random_openings_keep_only_games_the_learner_moved_in():
    torch.manual_seed(0)
    learner = PolicyValueNet(TICTACTOE, PG_NET).eval()
    batch, outcomes = play_against_pool(TICTACTOE, learner, [learner], 200,
                                        np.random.default_rng(1), opponent_random_moves=1.0,
                                        opening_moves=8)
    ends = np.flatnonzero(batch.dones)
    starts = np.concatenate([[0], ends[:-1] + 1])
    assert 0 < len(ends) < outcomes.games == 200  # some openings left the learner no move
    for start, end in zip(starts, ends, strict=True):
        assert np.all(np.diff(batch.ply[start:end + 1]) == 2)  # one learner, every other ply
    assert (batch.ply[starts] >= 2).any() and (batch.ply[starts] == 0).any()
    assert set(np.unique(batch.rewards[batch.dones])) <= {-1.0, 0.0, 1.0}


# ---- configuration ---------------------------------------------------------------------------
def test_configuration_round_trips_and_checks_ranges():
    config = apply_settings(default_config("ppo", "tictactoe"),
                            parse_assignment("ppo.epsilon=0.1"), "settings")
    assert config.ppo.epsilon == 0.1
    assert from_toml(to_toml(config)) == config
    with pytest.raises(PGConfigError, match="epsilon"):
        validate(apply_settings(config, {"ppo": {"epsilon": 1.5}}, "x"))
    with pytest.raises(PGConfigError, match="unknown setting 'epsilonn'"):
        apply_settings(config, parse_assignment("ppo.epsilonn=0.1"), "x")
    with pytest.raises(PGConfigError, match="baseline"):
        validate(apply_settings(PGConfig("reinforce", "tictactoe"),
                                {"update": {"baseline": "mean"}}, "x"))
    with pytest.raises(PGConfigError, match="moves-left head"):
        validate(apply_settings(config, {"network": {"moves_left_hidden": 8}}, "x"))


# ---- the run folder and the command line -----------------------------------------------------
SMALL_SETTINGS = {**TINY_PG, "trpo": {"value_steps": 2}, "ppo": {"epochs": 2}}
SMALL = [*set_flags(SMALL_SETTINGS), "--quiet"]


def _metrics(folder) -> list[dict]:
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("algo", ["reinforce", "a2c", "ppo", "trpo"])
def test_each_algorithm_runs_resumes_and_logs(tmp_path, algo):
    from zeroplay.pg.run import PGRun

    folder = tmp_path / algo
    start_pg_run(folder, SMALL_SETTINGS, algo).run(2)
    resumed = PGRun.open(folder, algo, "tictactoe", quiet=True)
    assert resumed.iteration == 2 and len(resumed.pool) == 2  # gen 0 and gen 2
    resumed.run(4)
    records = _metrics(folder)
    assert [r["iteration"] for r in records] == [1, 2, 3, 4]
    for key in ("entropy", "kl", "value_loss", "mean_return", "vs_pool", "elapsed"):
        assert key in records[-1]
    assert records[-1]["kl"] >= 0
    assert set(records[-1]["evaluation"]) >= {"vs_random", "vs_perfect", "optimal_rate"}
    assert json.loads((folder / "state.json").read_text())["pool"] == [2, 4]
    assert (folder / "best.pt").exists() and (folder / "latest.pt").exists()


def test_a_run_from_the_command_line_gives_an_agent(tmp_path):
    folder = tmp_path / "run"
    first = zeroplay("pg", "--algo", "a2c", "--game", "tictactoe", "--run", str(folder),
                     "--iterations", "2", *SMALL)
    assert first.returncode == 0, first.stderr
    evaluated = zeroplay("eval", str(folder / "best.pt"), "--sims", "0", "--game",
                         "tictactoe", "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    assert json.loads(evaluated.stdout)["overall"]["positions"] == 4520


def test_interrupt_while_saving_leaves_a_resumable_run(tmp_path):
    folder = tmp_path / "run"
    interrupted = zeroplay("pg", "--algo", "a2c", "--game", "tictactoe", "--run",
                           str(folder), "--iterations", "6", *SMALL,
                           env={"ZEROPLAY_INTERRUPT_AT": "saving:4"})
    assert interrupted.returncode == 130
    assert "consistent run" in interrupted.stderr and "Traceback" not in interrupted.stderr
    assert json.loads((folder / "state.json").read_text())["iteration"] == 4
    from zeroplay.pg.run import PGRun

    resumed = PGRun.open(folder, "a2c", "tictactoe", quiet=True)
    assert resumed.iteration == 4
    resumed.run(6)
    assert [r["iteration"] for r in _metrics(folder)] == [1, 2, 3, 4, 5, 6]


# ---- the commit point: a crash at any write of a save resumes to the same folder -------------
PG_WRITE_POINTS = ["saving:network", "saving", "saving:best", "saving:optimizer",
                   "saving:metrics", "saving:state", "saving:publish", "saving:cleanup"]


def _without_timings(value):
    return without(value, lambda key: "seconds" in key or key == "elapsed")


def pg_folder_contents(folder) -> dict:
    """What a resumed run must reproduce: the files, the state and metrics without
    timings, and the weights of latest.pt, best.pt and the pool."""
    state = _without_timings(json.loads((folder / "state.json").read_text()))
    names = ["latest.pt", "best.pt", *(f"gen_{g:04d}.pt" for g in state["pool"])]
    return {"files": sorted(p.name for p in folder.iterdir()), "state": state,
            "metrics": [_without_timings(m) for m in _metrics(folder)],
            "weights": {name: torch.load(folder / name, weights_only=True)["weights"]
                        for name in names}}


@pytest.fixture(scope="module")
def uninterrupted_pg(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("whole") / "run"
    start_pg_run(folder, SMALL_SETTINGS).run(4)
    return pg_folder_contents(folder)


@pytest.mark.parametrize("point", PG_WRITE_POINTS)
def test_a_crash_at_any_write_of_a_save_resumes_to_the_same_folder(tmp_path, crash_at, point,
                                                                   uninterrupted_pg):
    from zeroplay.pg.run import PGRun

    folder = tmp_path / "run"
    crash_at(point, 4, lambda: start_pg_run(folder, SMALL_SETTINGS).run(4))  # the second save
    committed = json.loads((folder / "state.json").read_text())["iteration"]
    assert committed == (4 if point in ("saving:publish", "saving:cleanup") else 2)
    resumed = PGRun.open(folder, "a2c", "tictactoe", quiet=True)
    assert resumed.iteration == committed
    resumed.run(4)
    contents = pg_folder_contents(folder)
    assert contents["files"] == uninterrupted_pg["files"]
    assert contents["state"] == uninterrupted_pg["state"]
    assert contents["metrics"] == uninterrupted_pg["metrics"]
    for name, weights in uninterrupted_pg["weights"].items():
        for key, tensor in weights.items():
            assert torch.equal(contents["weights"][name][key], tensor), (name, key)


@pytest.mark.parametrize("args, message", [
    (["--set", "ppo.epsilon=2"], "epsilon"),
    (["--set", "nonsense"], "SECTION.KEY=VALUE"),
    (["--set", "update.lr=1"], "unknown setting 'lr'"),
    (["--env", "cartpole", "--algo", "alphago"], "not alphago"),
    (["--env", "cartpole", "--algo", "ppo", "--set", "clip=2"], "clip = 2"),
])
def test_bad_settings_are_one_line(tmp_path, capsys, args, message):
    from zeroplay.cli.main import main

    if "--env" not in args:
        args = ["--algo", "ppo", "--game", "tictactoe", "--run", str(tmp_path / "r"), *args]
    assert main(["pg", *args]) == 2
    error = capsys.readouterr().err
    assert len(error.strip().splitlines()) == 1 and message in error
    assert not (tmp_path / "r").exists()


def test_a_run_refuses_another_algorithm_and_new_settings(tmp_path):
    from zeroplay.pg.run import PGRun, PGRunError

    folder = tmp_path / "run"
    PGRun.open(folder, "a2c", "tictactoe", SMALL_SETTINGS, quiet=True).run(2)
    with pytest.raises(PGRunError, match="a2c run"):
        PGRun.open(folder, "ppo", "tictactoe")
    with pytest.raises(PGRunError, match=r"ppo\.epsilon.*--override-config"):
        PGRun.open(folder, "a2c", "tictactoe", {"ppo": {"epsilon": 0.1}})


# ---- a short run beats random; A3C; the AlphaGo recipe; CartPole -------------------------------
def test_a_short_run_improves_on_random(tmp_path):
    from zeroplay.net.checkpoint import load_checkpoint
    from zeroplay.pg.evaluation import PolicyEvaluation
    from zeroplay.pg.run import PGRun

    settings = {"evaluation": {"every": 40, "perfect_games": 0},
                "update": {"learning_rate": 1e-3}}
    PGRun.open(tmp_path, "reinforce", "tictactoe", settings, quiet=True).run(40)
    evaluation = PolicyEvaluation(TICTACTOE, default_config("a2c", "tictactoe").evaluation, 0)
    start = evaluation.measure(load_checkpoint(tmp_path / "gen_0000.pt", TICTACTOE)[0])
    trained = evaluation.measure(load_checkpoint(tmp_path / "best.pt", TICTACTOE)[0])
    assert trained["vs_random"]["score"] > start["vs_random"]["score"] + 0.1
    assert trained["vs_random"]["score"] > 0.7
    assert trained["optimal_rate"] > start["optimal_rate"]


def test_connect_four_runs_are_measured_on_the_shipped_positions():
    # best.pt of a Connect Four run is chosen by the raw policy's mistakes on the shipped
    # 300 labelled positions (as the AlphaZero loop's), not by a score against random.
    from zeroplay.evaluate.mistakes import evaluate_agent, load_positions
    from zeroplay.games import CONNECT4
    from zeroplay.pg.evaluation import PolicyEvaluation, RawPolicyAgent

    torch.manual_seed(3)
    net = PolicyValueNet(CONNECT4, NetworkConfig(blocks=1, channels=8, value_hidden=8))
    config = default_config("ppo", "connect4").evaluation
    measured = PolicyEvaluation(CONNECT4, config, 0).measure(net)
    by_agent = evaluate_agent(RawPolicyAgent(CONNECT4, net), load_positions(CONNECT4))
    assert measured["positions"] == by_agent.overall.positions == 300
    assert measured["optimal_rate"] == pytest.approx(1.0 - by_agent.overall.mistake_rate)


def test_a3c_actors_feed_the_learner(tmp_path):
    from zeroplay.pg.run import PGRun

    settings = {**SMALL_SETTINGS, "a3c": {"actors": 2, "games_per_gradient": 8}}
    PGRun.open(tmp_path, "a3c", "tictactoe", settings, quiet=True).run(4)
    records = _metrics(tmp_path)
    assert [r["iteration"] for r in records] == [1, 2, 3, 4]
    assert {r["actor"] for r in records} <= {0, 1}
    assert all(r["staleness"] >= 0 and r["kl"] >= 0 for r in records)
    assert "optimal_rate" in records[-1]["evaluation"]


def test_a3c_replaces_an_actor_that_dies(tmp_path, monkeypatch):
    # The one actor exits as under kill -9 before sending its second gradient; the learner
    # starts another in its slot and the run goes on (without a replacement it would wait
    # for a gradient that never comes, and fail at the shortened timeout).
    from zeroplay.learn.actors import ACTOR_CRASH_AT_ENV
    from zeroplay.pg import a3c
    from zeroplay.pg.run import PGRun

    monkeypatch.setenv(ACTOR_CRASH_AT_ENV, "0:1")
    monkeypatch.setattr(a3c, "GRADIENT_TIMEOUT", 60.0)
    settings = {**SMALL_SETTINGS, "a3c": {"actors": 1, "games_per_gradient": 8}}
    PGRun.open(tmp_path, "a3c", "tictactoe", settings, quiet=True).run(4)
    records = _metrics(tmp_path)
    assert [r["iteration"] for r in records] == [1, 2, 3, 4]
    events = [e for r in records for e in r.get("actor_events", [])]
    # (the first gradient may be lost too: read while its actor exits, its tensors gone)
    assert events == [{"actor": 0, "exitcode": 137, "replaced": True}]



def test_a3c_a_dead_actors_late_gradient_does_not_count_for_its_successor():
    # Slot 0's first actor queued a gradient and died; its replacement (start 1) has sent
    # nothing. Reading the old gradient must leave the slot undelivered, or a replacement
    # that keeps dying would look fruitful and never stop the run.
    from zeroplay.pg.a3c import A3CActors

    actors = A3CActors.__new__(A3CActors)  # the bookkeeping only: no processes
    actors.starts, actors.delivered = [1, 0], [False, False]
    actors._note_delivery({"actor": 0, "actor_start": 0})
    assert actors.delivered == [False, False]
    actors._note_delivery({"actor": 0, "actor_start": 1})
    actors._note_delivery({"actor": 1, "actor_start": 0})
    assert actors.delivered == [True, True]

def test_the_alphago_recipe_gives_a_searchable_checkpoint(tmp_path):
    from zeroplay.pg.run import PGRun
    from zeroplay.play.agents import RandomAgent, make_agent
    from zeroplay.play.arena import play_match

    settings = {**SMALL_SETTINGS,
                "alphago": {"rl_iterations": 2, "value_games": 1000, "value_steps": 150}}
    run = PGRun.open(tmp_path, "alphago", "tictactoe", settings, quiet=True)
    run.run()
    records = _metrics(tmp_path)
    assert [r["iteration"] for r in records] == [1, 2, 3]
    value_stage = records[-1]
    assert value_stage["stage"] == "value" and value_stage["value_positions"] == 1000
    assert value_stage["held_out_value_loss"] < value_stage["held_out_value_loss_before"]
    searcher = make_agent(str(tmp_path / "best.pt"), TICTACTOE, seed=0, simulations=16,
                          rollout_weight=0.5)
    assert "rollout weight 0.5" in searcher.name
    result = play_match(TICTACTOE, searcher, RandomAgent(TICTACTOE, 0), 4)
    assert result.games == 4


def test_the_value_stage_changes_only_the_value_head():
    from zeroplay.pg.alphago import train_value_network

    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, PG_NET).eval()
    frozen = {k: v.clone() for k, v in net.state_dict().items() if not k.startswith("value")}
    config = apply_settings(default_config("alphago", "tictactoe"),
                            {"alphago": {"value_games": 100, "value_steps": 20}}, "x")
    stats = train_value_network(TICTACTOE, net, config, np.random.default_rng(0))
    assert stats["value_positions"] == 100
    after = net.state_dict()
    assert all(torch.equal(frozen[k], after[k]) for k in frozen)
    assert not torch.equal(after["value_head.4.weight"],
                           PolicyValueNet(TICTACTOE, PG_NET).state_dict()["value_head.4.weight"])


def test_cartpole_episodes_to_200_counts_the_first_long_episode():
    from zeroplay.pg.cartpole import CartPoleResult

    assert CartPoleResult([10, 150, 200, 500]).episodes_to_target == 3
    assert CartPoleResult([10, 199]).episodes_to_target is None


def test_reinforce_learns_to_balance_the_pole_a_little():
    pytest.importorskip("gymnasium", reason="CartPole needs Gymnasium (zeroplay[pg])")
    from zeroplay.pg.cartpole import CartPoleConfig, train_cartpole

    result, _ = train_cartpole(CartPoleConfig(episodes=120, seed=0))
    # a uniformly random policy balances about 22 steps on average
    assert np.mean(result.lengths[:20]) < 40 and result.mean_of_last(20) > 60


def test_cartpole_command_writes_its_run(tmp_path):
    pytest.importorskip("gymnasium", reason="CartPole needs Gymnasium (zeroplay[pg])")
    result = zeroplay("pg", "--algo", "reinforce", "--env", "cartpole", "--episodes", "5",
                      "--baseline", "none", "--run", str(tmp_path / "cp"))
    assert result.returncode == 0, result.stderr
    assert "cartpole reinforce (baseline none" in result.stdout
    summary = json.loads((tmp_path / "cp" / "summary.json").read_text())
    assert summary["episodes"] == 5 and summary["config"]["baseline"] == "none"
    assert len((tmp_path / "cp" / "metrics.jsonl").read_text().splitlines()) == 5
