"""Checkpoints: weights plus what is needed to rebuild the network. Loading never runs code
from the file (``torch.load(weights_only=True)`` accepts tensors and plain data only)."""

from __future__ import annotations

import io
import pickle
import warnings
from pathlib import Path

import torch

from zeroplay import __version__
from zeroplay.games import Game, get_game
from zeroplay.net.network import NetworkConfig, PolicyValueNet
from zeroplay.util.errors import UserError
from zeroplay.util.files import atomic_write_bytes  # the file and its folder synced

FORMAT = "zeroplay-checkpoint-1"


class CheckpointError(UserError):
    """A file that is not a usable checkpoint (reported to the user in one line)."""


def shipped_names() -> list[str]:
    """The names of the networks this install ships (``checkpoints/<name>.pt``), e.g.
    ``["connect4", "tictactoe"]``."""
    from importlib import resources

    import zeroplay.checkpoints as checkpoints

    return sorted(entry.name.removesuffix(".pt") for entry in resources.files(checkpoints)
                  .iterdir() if entry.name.endswith(".pt"))


def is_shipped_name(spec: str) -> bool:
    """Whether ``spec`` names a shipped network (``connect4`` or ``connect4.pt``)."""
    return "/" not in spec and spec.removesuffix(".pt") in shipped_names()


def resolve_checkpoint(name_or_path: str | Path) -> Path:
    """The checkpoint file ``name_or_path`` names: that file when it exists, else the shipped
    network of that name (``connect4``, ``connect4.pt``: found in the installed package, from
    any directory); ``CheckpointError`` naming the shipped ones when neither."""
    from zeroplay.checkpoints import shipped_checkpoint

    path = Path(name_or_path)
    if path.is_file():
        return path
    if is_shipped_name(str(name_or_path)):
        shipped = shipped_checkpoint(str(name_or_path).removesuffix(".pt"))
        if shipped is not None:
            return shipped
    names = ", ".join(shipped_names()) or "none in this install"
    raise CheckpointError(f"{name_or_path}: no such checkpoint file, nor a shipped network "
                          f"(shipped: {names})")


def save_checkpoint(path: Path, net: PolicyValueNet, generation: int, step: int,
                    extra: dict | None = None) -> None:
    payload = {
        "format": FORMAT,
        "game": net.game_name,
        "network": net.config.as_dict(),
        "generation": int(generation),
        "training_step": int(step),
        "zeroplay_version": __version__,
        "extra": dict(extra or {}),
        "weights": {k: v.detach().cpu() for k, v in net.state_dict().items()},
    }
    atomic_write_bytes(Path(path), lambda handle: torch.save(payload, handle))


def load_checkpoint(path: str | Path | bytes, game: Game | None = None,
                    device: torch.device | str = "cpu") -> tuple[PolicyValueNet, dict]:
    """The network and metadata in ``path`` (a file, a shipped network's name as
    ``resolve_checkpoint`` takes it, or a checkpoint file's bytes, as Ray's actors receive
    it); ``CheckpointError`` for anything else."""
    if isinstance(path, bytes):
        source, path = io.BytesIO(path), "<checkpoint bytes>"
    else:
        path = source = resolve_checkpoint(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # torch warns about old pickle protocols
            payload = torch.load(source, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        # weights_only refuses anything but tensors and plain data, before building it.
        detail = "holds objects other than tensors and plain data, refused"
        if "weights only load failed" not in str(error).lower():
            detail = "not a torch file"
        raise CheckpointError(f"{path}: not a zeroplay checkpoint ({detail})") from None
    except Exception:  # truncated or damaged archive
        raise CheckpointError(f"{path}: not a zeroplay checkpoint (truncated or damaged)") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a zeroplay checkpoint")
    try:
        saved_game = get_game(payload["game"])
        if game is not None and saved_game.name != game.name:
            raise CheckpointError(
                f"{path}: a {saved_game.name} checkpoint, not for {game.name}"
            )
        net = PolicyValueNet(saved_game, NetworkConfig(**payload["network"]))
        net.load_state_dict(payload["weights"])
    except CheckpointError:
        raise
    except Exception as error:
        raise CheckpointError(f"{path}: damaged checkpoint ({type(error).__name__})") from None
    meta = {k: v for k, v in payload.items() if k != "weights"}
    return net.to(device).eval(), meta
