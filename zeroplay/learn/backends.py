"""Which ``ActorBackend`` plays a run's games: ``make_actors`` reads the command line's
``ActorSettings`` and starts the in-process actors, local actor processes or Ray actors.

It lives apart from ``zeroplay.learn.actors`` (the interface and what the back-ends share)
so that the interface imports no back-end and each back-end imports only the interface:
no circle, and nothing to resolve at run time. Importing the Ray back-end does not import
Ray (it does so when Ray actors start)."""

from __future__ import annotations

import torch

from zeroplay.learn.actors import ActorBackend, ActorSettings, InProcessActors
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.process_actors import ProcessActors
from zeroplay.learn.ray_actors import RayActors


def make_actors(settings: ActorSettings, game_name: str, selfplay: SelfPlayConfig,
                device: torch.device, precision: str, run_seed: int) -> ActorBackend:
    """The actors ``settings`` ask for."""
    if settings.ray is not None:
        return RayActors(settings, game_name, selfplay, precision, run_seed)
    if settings.workers > 0:
        return ProcessActors(settings.workers, game_name, selfplay, settings, precision,
                             run_seed)
    return InProcessActors(game_name, selfplay, device, precision)
