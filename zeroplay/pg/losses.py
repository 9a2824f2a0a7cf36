"""The losses and estimators of the policy-gradient family, as plain functions of tensors and
arrays (no network, no game), so each can be checked against a hand-computed case.

Conventions: ``log_probs`` are per-action log-probabilities ``(n, actions)`` with illegal
actions masked out (``zeroplay.net.network.masked_log_softmax``); ``taken`` the log-probability
of the action played ``(n,)``. Every loss is to be minimised.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch


def entropy(log_probs: torch.Tensor) -> torch.Tensor:
    """Mean policy entropy ``H(pi) = -sum_a pi(a) log pi(a)`` (masked actions add 0)."""
    probs = log_probs.exp()
    return -(probs * log_probs.clamp_min(-30.0)).sum(dim=-1).mean()


def mean_kl(old_log_probs: torch.Tensor, new_log_probs: torch.Tensor) -> torch.Tensor:
    """Mean over states of ``KL(pi_old || pi_new)`` for full categorical distributions."""
    old = old_log_probs.clamp_min(-30.0)
    new = new_log_probs.clamp_min(-30.0)
    return (old.exp() * (old - new)).sum(dim=-1).mean()


def reinforce_loss(taken: torch.Tensor, advantages: torch.Tensor) -> torch.Tensor:
    """``-mean(A_t log pi(a_t | s_t))``: its gradient is minus REINFORCE's estimate of the
    policy gradient (``A_t`` the return, or the return minus a baseline)."""
    return -(advantages.detach() * taken).mean()


def ppo_clip_loss(taken: torch.Tensor, old_taken: torch.Tensor, advantages: torch.Tensor,
                  epsilon: float) -> tuple[torch.Tensor, torch.Tensor]:
    """PPO's clipped surrogate ``-mean(min(r A, clip(r, 1 - eps, 1 + eps) A))`` with
    ``r = pi(a|s) / pi_old(a|s)``, and the share of samples whose ratio was clipped."""
    ratio = torch.exp(taken - old_taken.detach())
    advantages = advantages.detach()
    unclipped = ratio * advantages
    clipped = ratio.clamp(1.0 - epsilon, 1.0 + epsilon) * advantages
    clip_fraction = ((ratio - 1.0).abs() > epsilon).float().mean()
    return -torch.minimum(unclipped, clipped).mean(), clip_fraction


def value_loss(values: torch.Tensor, returns: torch.Tensor) -> torch.Tensor:
    """Mean squared error of the value head against its targets."""
    return ((values - returns.detach()) ** 2).mean()


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = r_t + gamma G_{t+1}`` within each episode; ``dones[t]`` ends one at ``t``.
    Episodes lie one after another in the arrays; the last must end with a done."""
    returns = np.zeros(len(rewards), dtype=np.float64)
    following = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        if dones[t]:
            following = 0.0
        following = rewards[t] + gamma * following
        returns[t] = following
    return returns.astype(np.float32)


def gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, gamma: float,
        lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and the value targets (``A_t + V(s_t)``).

    ``delta_t = r_t + gamma V(s_{t+1}) - V(s_t)`` (``V`` after a done is 0) and
    ``A_t = delta_t + gamma lambda A_{t+1}`` within an episode. ``lam = 1`` gives the Monte
    Carlo return minus the baseline; ``lam = 0`` the one-step TD error."""
    advantages = np.zeros(len(rewards), dtype=np.float64)
    following = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        next_value = 0.0 if dones[t] else float(values[t + 1])
        if dones[t]:
            following = 0.0
        delta = rewards[t] + gamma * next_value - values[t]
        following = delta + gamma * lam * following
        advantages[t] = following
    advantages = advantages.astype(np.float32)
    return advantages, (advantages + values).astype(np.float32)


def conjugate_gradient(matrix_vector: Callable[[torch.Tensor], torch.Tensor],
                       b: torch.Tensor, iterations: int, tolerance: float = 1e-10
                       ) -> torch.Tensor:
    """Approximately solve ``M x = b`` for a symmetric positive-definite ``M`` known only
    through ``matrix_vector(v) = M v``."""
    x = torch.zeros_like(b)
    residual = b.clone()
    direction = b.clone()
    squared = residual.dot(residual)
    for _ in range(iterations):
        if squared < tolerance:
            break
        product = matrix_vector(direction)
        alpha = squared / direction.dot(product).clamp_min(1e-12)
        x += alpha * direction
        residual -= alpha * product
        new_squared = residual.dot(residual)
        direction = residual + (new_squared / squared) * direction
        squared = new_squared
    return x


def trpo_step(parameters: list[torch.Tensor],
              surrogate: Callable[[], torch.Tensor],
              kl: Callable[[], torch.Tensor],
              max_kl: float, cg_iterations: int = 10, damping: float = 0.1,
              backtracks: int = 10) -> dict:
    """One TRPO step on ``parameters`` (changed in place): the natural-gradient direction
    ``F^-1 g`` by conjugate gradient on Fisher-vector products (the Hessian of the mean KL
    at the current parameters, plus ``damping``), scaled to reach ``max_kl`` under the
    quadratic model, then halved until the true KL is within ``max_kl`` and the surrogate
    (to be maximised) improved. No step when no candidate passes.

    ``surrogate()`` and ``kl()`` are re-evaluated at the current parameters; ``kl()`` is the
    mean ``KL(pi_old || pi)`` against the fixed old policy (0 at the start)."""
    flat = torch.nn.utils.parameters_to_vector(parameters).detach()
    before = surrogate()
    gradient = torch.autograd.grad(before, parameters, allow_unused=True)
    gradient = _flatten(gradient, parameters)
    before = before.item()

    def fisher_vector(vector: torch.Tensor) -> torch.Tensor:
        first = _flatten(torch.autograd.grad(kl(), parameters, create_graph=True,
                                             allow_unused=True), parameters)
        second = torch.autograd.grad(first.dot(vector), parameters, allow_unused=True)
        return _flatten(second, parameters) + damping * vector

    result = {"accepted": False, "kl": 0.0, "improvement": 0.0, "step_fraction": 0.0}
    if not torch.isfinite(gradient).all() or gradient.abs().max() == 0:
        return result
    direction = conjugate_gradient(fisher_vector, gradient, cg_iterations)
    curvature = float(direction.dot(fisher_vector(direction)))
    if not curvature > 0:
        return result
    full_step = direction * np.sqrt(2.0 * max_kl / curvature)
    fraction = 1.0
    with torch.no_grad():
        for _ in range(backtracks):
            torch.nn.utils.vector_to_parameters(flat + fraction * full_step, parameters)
            divergence, improvement = float(kl()), float(surrogate()) - before
            if divergence <= max_kl and improvement > 0:
                return {"accepted": True, "kl": divergence, "improvement": improvement,
                        "step_fraction": fraction}
            fraction *= 0.5
        torch.nn.utils.vector_to_parameters(flat, parameters)
    return result


def _flatten(gradients, parameters: list[torch.Tensor]) -> torch.Tensor:
    return torch.cat([(g if g is not None else torch.zeros_like(p)).reshape(-1)
                      for g, p in zip(gradients, parameters, strict=True)])
