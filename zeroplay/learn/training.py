"""Training on the replay buffer: policy cross-entropy + value mean-squared error (+ the
moves-left head's mean-squared error, for a network with one)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from zeroplay.games import Game
from zeroplay.learn.config import TrainingConfig
from zeroplay.learn.samples import Samples
from zeroplay.net.network import PolicyValueNet, masked_log_softmax, memory_format_for


def augment(game: Game, planes, legal, policy, rng: np.random.Generator):
    """Each sample under a random board symmetry (planes and per-action arrays alike).

    Returns the transformed ``planes, legal, policy`` and, per sample, the index in
    ``game.symmetries`` of the symmetry applied to it (0, the identity, leaves it as it was).
    """
    choice = rng.integers(len(game.symmetries), size=len(planes))
    planes, legal, policy = planes.copy(), legal.copy(), policy.copy()
    for index, symmetry in enumerate(game.symmetries):
        rows = choice == index
        if index == 0 or not rows.any():
            continue  # symmetry 0 is the identity
        planes[rows] = game.transform_planes(planes[rows], symmetry)
        legal[rows] = game.transform_policy(legal[rows], symmetry)
        policy[rows] = game.transform_policy(policy[rows], symmetry)
    return planes, legal, policy, choice


@dataclass
class TrainStats:
    policy_loss: float
    value_loss: float
    policy_entropy: float
    target_entropy: float
    steps: int
    samples_seen: int
    learning_rate: float
    value_loss_by_stage: dict[str, float]  # opening / middle / end: thirds of the longest game
    moves_left_loss: float | None = None  # for a network with the head


def losses(logits: torch.Tensor, value: torch.Tensor, legal: torch.Tensor,
           target_policy: torch.Tensor, target_value: torch.Tensor):
    """The masked log-policy, the policy cross-entropy and the value mean-squared error (in
    float32, whatever the forward pass ran in)."""
    log_p = masked_log_softmax(logits.float(), legal)
    policy_loss = -(target_policy * log_p).sum(dim=1).mean()
    value_loss = torch.mean((value.float() - target_value) ** 2)
    return log_p, policy_loss, value_loss


def moves_left_loss(predicted: torch.Tensor, moves_left: torch.Tensor,
                    longest: int) -> torch.Tensor:
    """The moves-left head's mean squared error against the plies left as a share of the
    ``longest`` game, over the rows where they are known (``moves_left >= 0``; 0 when none)."""
    known = moves_left >= 0
    error = (predicted.float() - moves_left / longest) ** 2
    return (error * known).sum() / known.sum().clamp_min(1)


ROWS_PER_CALL = 4096  # positions one forward pass of ``network_outputs`` takes at most


def network_outputs(net: PolicyValueNet, planes: np.ndarray,
                    dtype: torch.dtype = torch.float32) -> tuple[torch.Tensor, torch.Tensor]:
    """The network's logits and values for ``planes``, in evaluation mode, without
    gradients (under bfloat16 autocast when ``dtype`` is bfloat16), in forward passes of at
    most ``ROWS_PER_CALL`` positions."""
    device = next(net.parameters()).device
    net.eval()
    logits, values = [], []
    with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16,
                                         enabled=dtype == torch.bfloat16):
        for first in range(0, max(1, len(planes)), ROWS_PER_CALL):  # none: one empty pass
            out = net(torch.from_numpy(planes[first:first + ROWS_PER_CALL]).to(device))
            logits.append(out[0])
            values.append(out[1])
    return torch.cat(logits), torch.cat(values)


def held_out_losses(net: PolicyValueNet, samples: Samples, cfg: TrainingConfig,
                    dtype: torch.dtype = torch.float32) -> dict[str, float]:
    """The policy and value losses on samples never trained on (the held-out games), with
    the value target training uses: a gap to the training losses is over-fitting."""
    device = next(net.parameters()).device
    logits, value = network_outputs(net, samples.planes, dtype)
    _, policy_loss, value_loss = losses(
        logits, value, torch.from_numpy(samples.legal).to(device),
        torch.from_numpy(samples.policy).to(device),
        torch.from_numpy(value_target(samples, cfg)).to(device))
    return {"policy_loss": float(policy_loss), "value_loss": float(value_loss)}


def value_target(samples: Samples, cfg: TrainingConfig) -> np.ndarray:
    """``(1 - w) * outcome + w * search value``, w = ``value_target_search_weight``."""
    weight = cfg.value_target_search_weight
    return ((1.0 - weight) * samples.value + weight * samples.search_value).astype(np.float32)


def make_optimizer(net: PolicyValueNet, cfg: TrainingConfig) -> torch.optim.Optimizer:
    """AdamW, fused (one kernel over all parameters a step, not a loop over them) on the
    devices that have the fused kernel: a small network's step is mostly that loop."""
    fused = next(net.parameters()).device.type in ("cpu", "cuda")
    return torch.optim.AdamW(net.parameters(), lr=cfg.learning_rate,
                             weight_decay=cfg.weight_decay, fused=fused)


def learning_rate(cfg: TrainingConfig, iteration: float) -> float:
    """The rate for ``iteration`` (from 1; fractional under a time budget,
    ``schedule_iteration``): cosine over ``cosine_iterations`` when set, else exponential
    decay; never below ``min_learning_rate``."""
    if cfg.cosine_iterations:
        done = min(1.0, (iteration - 1) / max(1, cfg.cosine_iterations - 1))
        low, high = cfg.min_learning_rate, cfg.learning_rate
        return low + (high - low) * 0.5 * (1.0 + math.cos(math.pi * done))
    return max(cfg.min_learning_rate, cfg.learning_rate * cfg.learning_rate_decay**iteration)


def schedule_iteration(iteration: int, length: int, seconds: float, minutes: float) -> float:
    """Where the learning-rate schedule stands at ``iteration`` of a schedule ``length``
    iterations long, ``seconds`` into a run with a budget of ``minutes`` (0: none): the
    iteration, or as far into the schedule as the budget is spent when that is further."""
    if not minutes:
        return float(iteration)
    spent = min(1.0, seconds / (60.0 * minutes))
    return max(float(iteration), spent * length)


def train(
    net: PolicyValueNet,
    optimizer: torch.optim.Optimizer,
    game: Game,
    buffer: Samples,
    cfg: TrainingConfig,
    iteration: float,
    rng: np.random.Generator,
    on_step=None,
    dtype: torch.dtype = torch.float32,
) -> TrainStats:
    """``cfg.steps_per_iteration`` optimiser steps on batches drawn from ``buffer``. With
    ``dtype`` bfloat16 the forward pass runs under autocast (weights and optimiser stay in
    float32; the losses are taken in float32); the layout is ``memory_format_for``'s."""
    device = next(net.parameters()).device
    low_precision = dtype == torch.bfloat16
    memory_format = memory_format_for(dtype, device)
    net.to(memory_format=memory_format)
    lr = learning_rate(cfg, iteration)
    for group in optimizer.param_groups:
        group["lr"] = lr
    net.train()
    totals = np.zeros(4)
    aux_total = 0.0
    stage_error = np.zeros(3)
    stage_count = np.zeros(3)
    stage_edges = np.array([game.max_game_length / 3, 2 * game.max_game_length / 3])
    for _ in range(cfg.steps_per_iteration):
        rows = rng.integers(len(buffer), size=min(cfg.batch_size, len(buffer)))
        batch = buffer.select(rows)
        planes, legal, policy = batch.planes, batch.legal, batch.policy
        if cfg.augment:
            planes, legal, policy, _ = augment(game, planes, legal, policy, rng)
        x = torch.from_numpy(planes).to(device).contiguous(memory_format=memory_format)
        mask = torch.from_numpy(legal).to(device)
        target_policy = torch.from_numpy(policy).to(device)
        target_value = torch.from_numpy(value_target(batch, cfg)).to(device)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=low_precision):
            logits, value, moves_left = net.with_moves_left(x)
        log_p, policy_loss, value_loss = losses(logits, value, mask, target_policy,
                                                target_value)
        loss = policy_loss + value_loss
        if moves_left is not None:
            aux_loss = moves_left_loss(moves_left, torch.from_numpy(batch.moves_left).to(device),
                                       game.max_game_length)
            loss = loss + cfg.moves_left_weight * aux_loss
            aux_total += aux_loss.item()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        with torch.no_grad():
            p = log_p.exp()
            entropy = -(p * log_p.clamp_min(-30)).sum(dim=1).mean()
            target_log = torch.log(target_policy.clamp_min(1e-12))
            target_entropy = -(target_policy * target_log).sum(dim=1).mean()
            errors = ((value.float() - target_value) ** 2).cpu().numpy()
        stages = np.searchsorted(stage_edges, buffer.ply[rows], side="right")
        np.add.at(stage_error, stages, errors)
        np.add.at(stage_count, stages, 1)
        totals += [policy_loss.item(), value_loss.item(), entropy.item(), target_entropy.item()]
        if on_step:
            on_step()
    net.to(memory_format=torch.contiguous_format).eval()
    steps = cfg.steps_per_iteration
    mean = totals / max(1, steps)
    return TrainStats(policy_loss=mean[0], value_loss=mean[1], policy_entropy=mean[2],
                      target_entropy=mean[3], steps=steps,
                      samples_seen=steps * cfg.batch_size, learning_rate=lr,
                      value_loss_by_stage={
                          name: float(stage_error[i] / stage_count[i])
                          for i, name in enumerate(("opening", "middle", "end"))
                          if stage_count[i]
                      },
                      moves_left_loss=(aux_total / max(1, steps)
                                       if net.moves_left_head is not None else None))
