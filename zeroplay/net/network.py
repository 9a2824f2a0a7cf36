"""The two-headed residual network (AlphaGo Zero's shape, much smaller) and its evaluator."""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional
from torch.nn.utils.fusion import fuse_conv_bn_eval

from zeroplay.games import Game
from zeroplay.util.choices import PRECISIONS
from zeroplay.util.settings import setting


@dataclass(frozen=True)
class NetworkConfig:
    # Upper bounds keep a typo from allocating gigabytes; they are far above useful sizes.
    blocks: int = setting(5, 0, 64)
    channels: int = setting(64, 1, 1024)
    value_hidden: int = setting(64, 1, 4096)
    # An auxiliary head predicting the share of the game still to play (trained beside the
    # two heads as a regulariser of the tower; search never reads it). 0: no such head.
    moves_left_hidden: int = setting(0, 0, 4096)

    def as_dict(self) -> dict:
        return asdict(self)


class ResidualBlock(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = functional.relu(self.bn1(self.conv1(x)))
        return functional.relu(x + self.bn2(self.conv2(y)))


class PolicyValueNet(nn.Module):
    """Input ``(n, planes, rows, cols)``; output policy logits ``(n, actions)`` and a value
    in [-1, 1] for the side to move ``(n,)``. With ``moves_left_hidden``, ``with_moves_left``
    also gives the moves-left head's estimate of the plies still to play, as a share of the
    game's longest length ``(n,)``."""

    def __init__(self, game: Game, config: NetworkConfig):
        super().__init__()
        self.game_name = game.name
        self.config = config
        rows, cols = game.board_shape
        c = config.channels
        self.stem = nn.Sequential(
            nn.Conv2d(game.num_planes, c, 3, padding=1, bias=False), nn.BatchNorm2d(c), nn.ReLU()
        )
        self.tower = nn.Sequential(*[ResidualBlock(c) for _ in range(config.blocks)])
        self.policy_head = nn.Sequential(
            nn.Conv2d(c, 2, 1, bias=False), nn.BatchNorm2d(2), nn.ReLU(), nn.Flatten(),
            nn.Linear(2 * rows * cols, game.num_actions),
        )  # fmt: skip
        self.value_head = nn.Sequential(
            nn.Conv2d(c, 1, 1, bias=False), nn.BatchNorm2d(1), nn.ReLU(), nn.Flatten(),
            nn.Linear(rows * cols, config.value_hidden), nn.ReLU(),
            nn.Linear(config.value_hidden, 1), nn.Tanh(),
        )  # fmt: skip
        self.moves_left_head = nn.Sequential(
            nn.Conv2d(c, 1, 1, bias=False), nn.BatchNorm2d(1), nn.ReLU(), nn.Flatten(),
            nn.Linear(rows * cols, config.moves_left_hidden), nn.ReLU(),
            nn.Linear(config.moves_left_hidden, 1), nn.Sigmoid(),
        ) if config.moves_left_hidden else None  # fmt: skip

    def forward(self, planes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.tower(self.stem(planes))
        return self.policy_head(x), self.value_head(x).squeeze(-1)

    def with_moves_left(self, planes: torch.Tensor
                        ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """``forward``'s two outputs and the moves-left head's (None without one), from one
        pass through the tower."""
        x = self.tower(self.stem(planes))
        moves_left = (self.moves_left_head(x).squeeze(-1)
                      if self.moves_left_head is not None else None)
        return self.policy_head(x), self.value_head(x).squeeze(-1), moves_left


def fused_for_inference(net: PolicyValueNet) -> PolicyValueNet:
    """A copy of ``net`` in eval mode with every BatchNorm folded into the convolution before
    it: the same outputs (to float rounding), one pass less over each activation."""
    net = copy.deepcopy(net).eval()
    net.moves_left_head = None  # searches read only the policy and the value
    for block in net.tower:
        block.conv1, block.bn1 = fuse_conv_bn_eval(block.conv1, block.bn1), nn.Identity()
        block.conv2, block.bn2 = fuse_conv_bn_eval(block.conv2, block.bn2), nn.Identity()
    for sequence in (net.stem, net.policy_head, net.value_head):
        sequence[0] = fuse_conv_bn_eval(sequence[0], sequence[1])
        sequence[1] = nn.Identity()
    return net


def masked_log_softmax(logits: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
    """Log-probabilities with illegal actions masked out before the softmax."""
    return torch.log_softmax(logits.masked_fill(~legal, -1e9), dim=-1)


def pick_device(name: str | None = None) -> torch.device:
    """``name`` if given, else CUDA when present, else the CPU."""
    if name:
        from zeroplay.util.errors import UserError

        try:
            device = torch.device(name)
        except RuntimeError:  # torch's message lists every device type it knows
            raise UserError(f"--device {name}: not a torch device; use cpu, cuda or "
                            "cuda:N") from None
        if device.type == "cuda" and not torch.cuda.is_available():
            raise UserError(f"--device {name}: no CUDA GPU is available here")
        return device
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _cpu_has_amx() -> bool:
    # A private torch helper; without it (another torch) assume no AMX and stay in float32.
    probe = getattr(torch.cpu, "_is_amx_tile_supported", None)
    return bool(probe and probe())


def compute_dtype(device: torch.device, precision: str = "auto") -> torch.dtype:
    """The dtype the network runs in. ``auto`` picks bfloat16 where the hardware does it
    fast (a CPU with AMX tiles, a CUDA GPU with bfloat16) and float32 elsewhere: on a
    CPU without AMX, bfloat16 convolutions are emulated and slower than float32."""
    if precision not in PRECISIONS:
        from zeroplay.util.errors import UserError

        raise UserError(f"precision {precision!r}: expected one of {', '.join(PRECISIONS)}")
    if precision != "auto":
        return getattr(torch, precision)
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float32
    if device.type == "cpu" and _cpu_has_amx():
        return torch.bfloat16
    return torch.float32


def memory_format_for(dtype: torch.dtype, device: torch.device) -> torch.memory_format:
    """Channels-last on a CPU, which oneDNN's kernels prefer in both dtypes, and for bfloat16
    anywhere; the default layout for float32 on a GPU (README, "Precision": the speed-ups)."""
    if device.type == "cpu" or dtype == torch.bfloat16:
        return torch.channels_last
    return torch.contiguous_format


class NetworkEvaluator:
    """Priors and values from the network, one forward pass per batch of leaves.

    It evaluates a BatchNorm-folded snapshot of ``net`` taken at construction (about 10%
    more evaluations a second here), so later training of ``net`` does not reach it. The
    snapshot runs in ``compute_dtype(device, precision)``, in ``memory_format_for`` that dtype
    and device (``zeroplay bench`` compares the speed with float32).
    """

    compiled_kind = None
    needs_planes = True

    def __init__(self, net: PolicyValueNet, device: torch.device | None = None,
                 precision: str = "auto"):
        self.device = device or next(net.parameters()).device
        self.dtype = compute_dtype(self.device, precision)
        self.memory_format = memory_format_for(self.dtype, self.device)
        self.net = fused_for_inference(net.to(self.device)).to(
            dtype=self.dtype, memory_format=self.memory_format)
        self.seconds = 0.0  # time spent here, for the self-play breakdown
        self.positions = 0

    def evaluate(self, game, planes, legal, states):
        import time

        start = time.perf_counter()
        with torch.inference_mode():
            x = torch.from_numpy(planes).to(self.device, self.dtype).contiguous(
                memory_format=self.memory_format)
            mask = torch.from_numpy(legal).to(self.device)
            logits, values = self.net(x)
            priors = masked_log_softmax(logits.float(), mask).exp()
            result = (priors.cpu().numpy(), values.float().cpu().numpy())
        self.seconds += time.perf_counter() - start
        self.positions += len(planes)
        return result

    def policy_value(self, game: Game, state: np.ndarray) -> tuple[np.ndarray, float]:
        """The raw network's policy and value for one position."""
        planes = game.encode(state)[None]
        legal = game.legal_mask(state)[None]
        priors, values = self.evaluate(game, planes, legal, state[None])
        return priors[0], float(values[0])
