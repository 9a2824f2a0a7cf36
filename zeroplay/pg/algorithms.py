"""One update of each algorithm from a batch of the learner's trajectories.

The network stays in eval mode throughout an update (BatchNorm on fixed running
statistics), so the policy that sampled the moves is exactly the one the losses
differentiate: PPO's ratios start at 1 and the logged KL compares two evaluations of the
same function. Between updates the statistics move toward the last batch's
(``refresh_batchnorm``); that change is not part of the logged KL.

* ``reinforce``: Monte Carlo returns ``G_t``; with ``baseline = "value"`` the advantage
  ``G_t - V(s_t)`` and the value head regressed on ``G_t``; one gradient step a batch.
* ``a2c`` (and ``a3c``'s actors): GAE(lambda) advantages from the value head; one step.
* ``ppo``: the clipped surrogate over ``epochs`` passes of minibatches.
* ``trpo``: a KL-constrained natural-gradient step of the policy (``losses.trpo_step``),
  then a few Adam steps of the value head alone (the policy's KL stays as the step left it).
"""

from __future__ import annotations

import numpy as np
import torch

from zeroplay.learn.samples import Trajectories
from zeroplay.net.network import PolicyValueNet, masked_log_softmax
from zeroplay.pg import losses
from zeroplay.pg.config import PGConfig


def refresh_batchnorm(net: PolicyValueNet, planes: np.ndarray, momentum: float | None) -> None:
    """Move every BatchNorm's running statistics toward those of ``planes`` (a share
    ``momentum``; None: set them to the batch's), between updates. Without it the
    statistics keep their initial values and a unit whose inputs are all negative stays
    dead (a value head's single channel did, so its value was the same everywhere)."""
    layers = [m for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    saved = [m.momentum for m in layers]
    for layer in layers:
        layer.momentum = momentum
        if momentum is None:
            layer.reset_running_stats()
    net.train()
    with torch.no_grad():
        net(torch.from_numpy(planes))
    net.eval()
    for layer, value in zip(layers, saved, strict=True):
        layer.momentum = value


def value_parameters(net: PolicyValueNet) -> list[torch.nn.Parameter]:
    return list(net.value_head.parameters())


def policy_parameters(net: PolicyValueNet) -> list[torch.nn.Parameter]:
    """Everything the policy depends on: stem, tower and policy head."""
    value_ids = {id(p) for p in value_parameters(net)}
    return [p for p in net.parameters() if id(p) not in value_ids]


def make_optimizer(net: PolicyValueNet, config: PGConfig) -> torch.optim.Optimizer:
    """AdamW over the whole network; TRPO's over the value head alone (its policy moves by
    the natural-gradient step)."""
    parameters = value_parameters(net) if config.algo == "trpo" else list(net.parameters())
    return torch.optim.AdamW(parameters, lr=config.update.learning_rate,
                             weight_decay=config.update.weight_decay)


def advantages_and_targets(batch: Trajectories, config: PGConfig
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Per step: the advantage the policy gradient weighs ``log pi`` by, and the value
    head's regression target."""
    u = config.update
    if config.algo in ("reinforce", "alphago"):
        returns = losses.discounted_returns(batch.rewards, batch.dones, u.gamma)
        if u.baseline == "value":
            return returns - batch.values, returns
        return returns, returns
    return losses.gae(batch.rewards, batch.values, batch.dones, u.gamma, u.gae_lambda)


def normalized(advantages: np.ndarray, config: PGConfig) -> np.ndarray:
    """Advantages scaled to unit standard deviation over the batch, and centred, except
    for REINFORCE without a baseline (centring would be a baseline: the batch mean)."""
    plain = config.algo in ("reinforce", "alphago") and config.update.baseline == "none"
    centre = 0.0 if plain else float(np.mean(advantages))
    return ((advantages - centre) / (np.std(advantages) + 1e-8)).astype(np.float32)


class BatchTensors:
    """A batch's arrays as tensors, with forward passes over all or some of its rows."""

    def __init__(self, batch: Trajectories, advantages: np.ndarray, targets: np.ndarray):
        self.planes = torch.from_numpy(batch.planes)
        self.legal = torch.from_numpy(batch.legal)
        self.actions = torch.from_numpy(batch.actions)
        self.old_log_probs = torch.from_numpy(batch.log_probs)
        self.old_taken = torch.from_numpy(batch.taken_log_probs)
        self.advantages = torch.from_numpy(np.asarray(advantages, dtype=np.float32))
        self.targets = torch.from_numpy(np.asarray(targets, dtype=np.float32))

    def forward(self, net: PolicyValueNet, rows: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Masked log-probabilities, the taken actions' log-probabilities, values."""
        planes, legal, actions = self.planes, self.legal, self.actions
        if rows is not None:
            planes, legal, actions = planes[rows], legal[rows], actions[rows]
        logits, values = net(planes)
        log_probs = masked_log_softmax(logits, legal)
        return log_probs, log_probs.gather(1, actions[:, None]).squeeze(1), values


def _gradient_step(net: PolicyValueNet, optimizer: torch.optim.Optimizer,
                   loss: torch.Tensor, max_norm: float) -> None:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), max_norm)
    optimizer.step()


def actor_critic_loss(net: PolicyValueNet, data: BatchTensors, config: PGConfig
                      ) -> tuple[torch.Tensor, dict]:
    """REINFORCE's / A2C's loss on the whole batch: policy gradient, value loss (unless
    REINFORCE without a baseline) and the entropy bonus."""
    u = config.update
    log_probs, taken, values = data.forward(net)
    policy_loss = losses.reinforce_loss(taken, data.advantages)
    v_loss = losses.value_loss(values, data.targets)
    h = losses.entropy(log_probs)
    uses_value = not (config.algo in ("reinforce", "alphago") and u.baseline == "none")
    loss = policy_loss - u.entropy_beta * h + (u.value_coef * v_loss if uses_value else 0.0)
    return loss, {"policy_loss": policy_loss.item(), "value_loss": v_loss.item(),
                  "entropy": h.item()}


def update_actor_critic(net, optimizer, data: BatchTensors, config: PGConfig) -> dict:
    loss, stats = actor_critic_loss(net, data, config)
    _gradient_step(net, optimizer, loss, config.update.max_grad_norm)
    return stats


def update_ppo(net, optimizer, data: BatchTensors, config: PGConfig,
               rng: np.random.Generator) -> dict:
    u, p = config.update, config.ppo
    totals = np.zeros(4)
    count = 0
    size = len(data.actions)
    for _ in range(p.epochs):
        order = torch.from_numpy(rng.permutation(size))
        for start in range(0, size, p.minibatch):
            rows = order[start:start + p.minibatch]
            log_probs, taken, values = data.forward(net, rows)
            policy_loss, clipped = losses.ppo_clip_loss(
                taken, data.old_taken[rows], data.advantages[rows], p.epsilon)
            v_loss = losses.value_loss(values, data.targets[rows])
            h = losses.entropy(log_probs)
            _gradient_step(net, optimizer,
                           policy_loss + u.value_coef * v_loss - u.entropy_beta * h,
                           u.max_grad_norm)
            totals += [policy_loss.item(), v_loss.item(), h.item(), clipped.item()]
            count += 1
    mean = totals / max(1, count)
    return {"policy_loss": mean[0], "value_loss": mean[1], "entropy": mean[2],
            "clip_fraction": mean[3]}


def update_trpo(net, optimizer, data: BatchTensors, config: PGConfig) -> dict:
    u, t = config.update, config.trpo
    advantages = data.advantages
    parameters = policy_parameters(net)
    before: dict = {}

    def surrogate() -> torch.Tensor:
        log_probs, taken, _ = data.forward(net)
        ratio = torch.exp(taken - data.old_taken)
        h = losses.entropy(log_probs)
        before.setdefault("entropy", h.item())
        return (ratio * advantages).mean() + u.entropy_beta * h

    def kl() -> torch.Tensor:
        log_probs, _, _ = data.forward(net)
        return losses.mean_kl(data.old_log_probs, log_probs)

    step = losses.trpo_step(parameters, surrogate, kl, t.max_kl, t.cg_iterations,
                            t.damping, t.backtracks)
    v_loss = torch.tensor(0.0)
    for _ in range(t.value_steps):
        _, _, values = data.forward(net)
        v_loss = losses.value_loss(values, data.targets)
        _gradient_step(net, optimizer, v_loss, u.max_grad_norm)
    return {"policy_loss": -step["improvement"], "value_loss": v_loss.item(),
            "entropy": before.get("entropy", 0.0), "trpo_accepted": step["accepted"],
            "trpo_step_fraction": step["step_fraction"]}


def update(net: PolicyValueNet, optimizer: torch.optim.Optimizer, batch: Trajectories,
           config: PGConfig, rng: np.random.Generator) -> dict:
    """One update of ``config.algo`` from ``batch``; returns its statistics, with the mean
    KL between the policy before and after it on the batch's positions and the mean
    return (the learner's mean result) of the batch."""
    advantages, targets = advantages_and_targets(batch, config)
    if config.update.normalize_advantages:
        advantages = normalized(advantages, config)
    data = BatchTensors(batch, advantages, targets)
    net.eval()
    if config.algo == "ppo":
        stats = update_ppo(net, optimizer, data, config, rng)
    elif config.algo == "trpo":
        stats = update_trpo(net, optimizer, data, config)
    else:
        stats = update_actor_critic(net, optimizer, data, config)
    with torch.no_grad():
        log_probs, _, _ = data.forward(net)
        stats["kl"] = float(losses.mean_kl(data.old_log_probs, log_probs))
    # The next batch is played, and the next update taken, with the refreshed statistics.
    refresh_batchnorm(net, batch.planes, config.update.batchnorm_momentum or None)
    stats["mean_return"] = float(batch.rewards[batch.dones].mean())
    stats["advantage_std"] = float(np.std(advantages))
    stats["positions"] = len(batch)
    return stats
