"""REINFORCE on CartPole-v1 (Gymnasium's, the optional extra ``zeroplay[pg]``): the
single-agent check of the learner, the text's worked example.

One update per episode: the policy network (4 inputs, one hidden layer of ``hidden``
units, 2 actions) steps along ``G_t log pi(a_t | s_t)``; with ``baseline = "value"`` along
``(G_t - V(s_t))``, ``V`` a network of the same shape regressed on ``G_t``. Measured: the
episode at which the pole is first balanced for 200 steps.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from zeroplay.pg import losses
from zeroplay.pg.config import BASELINES, PGConfigError, read_recipes, typed
from zeroplay.util.errors import UserError
from zeroplay.util.settings import SettingError, check_ranges, setting

TARGET_STEPS = 200


class MissingGymnasiumError(UserError):
    """CartPole needs the optional Gymnasium package."""


@dataclass(frozen=True)
class CartPoleConfig:
    episodes: int = setting(500, 1, 1_000_000)
    seed: int = setting(0, 0)
    hidden: int = setting(64, 1, 4096)  # units of the hidden layer (policy and value)
    learning_rate: float = setting(1e-2, 0, 10, open_low=True)
    value_learning_rate: float = setting(1e-2, 0, 10, open_low=True)
    gamma: float = setting(0.99, 0, 1)
    entropy_beta: float = setting(0.0, 0, 10)
    baseline: str = "value"  # "none" or "value"
    max_steps: int = setting(500, 1, 100_000)  # CartPole-v1's own limit is 500
    stop_at_target: bool = False  # stop at the first episode of TARGET_STEPS steps

    def __post_init__(self) -> None:
        if self.baseline not in BASELINES:
            raise PGConfigError(f"baseline = {self.baseline!r}: expected one of "
                                f"{', '.join(BASELINES)}")


# CartPole's recipes (a table per method; only reinforce runs here), beside this module.
RECIPES = Path(__file__).with_suffix(".toml")


def recipe(algo: str = "reinforce") -> dict:
    """``algo``'s settings in ``RECIPES``, type-checked (a bad one: a ``PGConfigError`` line
    naming the file, the method and the key)."""
    return typed(CartPoleConfig, read_recipes(RECIPES).get(algo, {}), f"{RECIPES} [{algo}]")


def cartpole_config(settings: dict) -> CartPoleConfig:
    """The recipe under flat settings (``--set learning_rate=0.005``), checked."""
    settings = {k: v for k, v in settings.items() if k not in ("algo", "game", "env")}
    changes = typed(CartPoleConfig, settings, "cartpole")
    config = CartPoleConfig(**{**recipe(), **changes})
    try:
        check_ranges(config, "cartpole: ")
    except SettingError as error:
        raise PGConfigError(str(error)) from None
    return config


def make_env(seed: int):
    try:
        import gymnasium
    except ImportError:
        raise MissingGymnasiumError("--env cartpole needs Gymnasium: pip install 'zeroplay[pg]'"
                               ) from None
    env = gymnasium.make("CartPole-v1")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def mlp(inputs: int, hidden: int, outputs: int) -> nn.Module:
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, outputs))


@dataclass
class CartPoleResult:
    lengths: list[int] = field(default_factory=list)  # steps balanced, per episode
    elapsed: list[float] = field(default_factory=list)  # seconds from the start, per episode
    seconds: float = 0.0

    @property
    def episodes_to_target(self) -> int | None:
        """The (1-based) episode that first lasted ``TARGET_STEPS`` steps; None if none."""
        for index, length in enumerate(self.lengths):
            if length >= TARGET_STEPS:
                return index + 1
        return None

    def mean_of_last(self, count: int) -> float:
        return float(np.mean(self.lengths[-count:])) if self.lengths else 0.0


def train_cartpole(config: CartPoleConfig, on_episode=None) -> tuple[CartPoleResult,
                                                                       nn.Module]:
    """REINFORCE for ``config.episodes`` episodes (fewer with ``stop_at_target``)."""
    env = make_env(config.seed)
    torch.manual_seed(config.seed)
    policy = mlp(4, config.hidden, 2)
    value = mlp(4, config.hidden, 1)
    policy_optimizer = torch.optim.Adam(policy.parameters(), lr=config.learning_rate)
    value_optimizer = torch.optim.Adam(value.parameters(), lr=config.value_learning_rate)
    result = CartPoleResult()
    started = time.perf_counter()
    for episode in range(config.episodes):
        observation, _ = env.reset(seed=config.seed * 100_003 + episode)
        observations, actions, rewards = [], [], []
        for _ in range(config.max_steps):
            with torch.no_grad():
                logits = policy(torch.as_tensor(observation, dtype=torch.float32))
                action = int(torch.distributions.Categorical(logits=logits).sample())
            observations.append(observation)
            actions.append(action)
            observation, reward, terminated, truncated, _ = env.step(action)
            rewards.append(float(reward))
            if terminated or truncated:
                break
        dones = np.zeros(len(rewards), dtype=np.bool_)
        dones[-1] = True
        returns = torch.from_numpy(losses.discounted_returns(np.array(rewards), dones,
                                                             config.gamma))
        states = torch.as_tensor(np.array(observations), dtype=torch.float32)
        log_probs = torch.log_softmax(policy(states), dim=-1)
        taken = log_probs.gather(1, torch.as_tensor(actions)[:, None]).squeeze(1)
        advantages = returns
        if config.baseline == "value":
            predicted = value(states).squeeze(1)
            advantages = returns - predicted.detach()
            value_optimizer.zero_grad()
            losses.value_loss(predicted, returns).backward()
            value_optimizer.step()
        loss = losses.reinforce_loss(taken, advantages) - config.entropy_beta * \
            losses.entropy(log_probs)
        policy_optimizer.zero_grad()
        loss.backward()
        policy_optimizer.step()
        result.lengths.append(len(rewards))
        result.elapsed.append(time.perf_counter() - started)
        if on_episode:
            on_episode(episode + 1, len(rewards))
        if config.stop_at_target and len(rewards) >= TARGET_STEPS:
            break
    env.close()
    result.seconds = time.perf_counter() - started
    return result, policy


def run_cartpole_command(args: argparse.Namespace, settings: dict) -> int:
    """``zeroplay pg --algo reinforce --env cartpole``: train, print progress and the
    episode that first reached 200 steps; ``--run DIR`` keeps config, metrics, policy."""
    from tqdm import tqdm

    if args.algo != "reinforce":
        raise UserError(f"--env cartpole runs --algo reinforce, not {args.algo}")
    if "update" in settings:  # --baseline arrives as [update] baseline
        update = settings.pop("update")
        settings = {**settings, **update}
    if args.episodes:
        settings["episodes"] = args.episodes
    config = cartpole_config(settings)
    folder = Path(args.run) if args.run else None
    if folder is not None and folder.exists() and any(folder.iterdir()):
        raise UserError(f"{folder} is not empty: a CartPole run needs a new folder")
    with tqdm(total=config.episodes, desc="cartpole", unit="episode", leave=False,
              disable=args.quiet or None) as bar:
        def on_episode(episode: int, length: int) -> None:
            bar.update(1)
            bar.set_postfix_str(f"last {length} steps")

        result, policy = train_cartpole(config, on_episode)
    reached = result.episodes_to_target
    summary = {"config": asdict(config), "episodes": len(result.lengths),
               "episodes_to_200": reached, "mean_length_last_20": result.mean_of_last(20),
               "seconds": round(result.seconds, 2)}
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "config.json").write_text(json.dumps(asdict(config), indent=1) + "\n")
        # One line an episode: its steps (its return: 1 a step) and the wall time at its
        # end, which zeroplay report draws the learning curves against.
        (folder / "metrics.jsonl").write_text("".join(
            json.dumps({"episode": i + 1, "length": n, "elapsed": round(t, 3)}) + "\n"
            for i, (n, t) in enumerate(zip(result.lengths, result.elapsed, strict=True))))
        (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        torch.save(policy.state_dict(), folder / "policy.pt")
    if not args.quiet:
        print(f"cartpole reinforce (baseline {config.baseline}, seed {config.seed}): "
              + (f"first 200-step episode at episode {reached}" if reached
                 else f"no 200-step episode in {len(result.lengths)}")
              + f"; mean of the last 20 episodes {result.mean_of_last(20):.0f} steps; "
              f"{result.seconds:.0f} s")
    return 0
