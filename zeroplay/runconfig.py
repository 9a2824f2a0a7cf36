"""The configuration of a self-play run: typed dataclasses, stored as TOML in the run folder."""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from pathlib import Path

from zeroplay.errors import UserError
from zeroplay.network import DEFAULT_NETWORKS, NetworkConfig


@dataclass(frozen=True)
class SelfPlayConfig:
    games_per_iteration: int = 64  # played at once: one network call per batch of leaves
    simulations: int = 100
    c_puct: float = 1.5
    fpu_reduction: float = 0.25
    dirichlet_epsilon: float = 0.25
    temperature_moves: int = 8  # sample moves by visit counts for this many plies, then best
    # Share of moves played uniformly at random (the position's search target is still
    # recorded): reaches positions that good play never visits, which the raw policy must
    # also handle.
    random_move_fraction: float = 0.0
    resign_threshold: float = -1.0  # resign below this root value; -1 never resigns
    no_resign_fraction: float = 0.2  # share of games that never resign (measures false ones)


@dataclass(frozen=True)
class TrainingConfig:
    batch_size: int = 256
    steps_per_iteration: int = 100
    learning_rate: float = 2e-3
    learning_rate_decay: float = 1.0  # multiplied in every iteration
    min_learning_rate: float = 1e-4
    weight_decay: float = 1e-4
    window_generations: int = 8  # replay buffer: samples of the last N iterations
    # Value target = (1 - w) * final outcome + w * root search value. The outcome is exact
    # but noisy (one game; exploration moves late in it); the search value is less noisy
    # and exact where the solver proved the root.
    value_target_search_weight: float = 0.0
    augment: bool = True  # a random board symmetry for every sample


@dataclass(frozen=True)
class GatingConfig:
    games: int = 40
    simulations: int = 100
    threshold: float = 0.55  # promote when the new network scores at least this
    always_promote: bool = False  # AlphaZero style: every new network becomes the best
    opening_moves: int = 2


@dataclass(frozen=True)
class EvaluationConfig:
    """A match against a fixed opponent every few iterations: strength over generations on
    one scale (the gating Elo is chained, and inflates)."""

    opponent: str = ""  # an agent spec, e.g. "mcts:1000"; empty: no evaluation
    games: int = 20
    simulations: int = 200  # of the network under test
    every: int = 5  # iterations


@dataclass(frozen=True)
class RunConfig:
    game: str
    iterations: int = 20
    seed: int = 0
    network: NetworkConfig = field(default_factory=NetworkConfig)
    selfplay: SelfPlayConfig = field(default_factory=SelfPlayConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    gating: GatingConfig = field(default_factory=GatingConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)


def default_config(game: str) -> RunConfig:
    """The committed default configuration for ``game``."""
    if game == "tictactoe":
        return RunConfig(
            game=game,
            iterations=60,
            network=DEFAULT_NETWORKS[game],
            selfplay=SelfPlayConfig(games_per_iteration=128, simulations=64,
                                    temperature_moves=9, random_move_fraction=0.3),
            training=TrainingConfig(batch_size=128, steps_per_iteration=150,
                                    learning_rate_decay=0.95, window_generations=6),
            gating=GatingConfig(games=20, simulations=64, always_promote=True,
                                opening_moves=0),
        )  # fmt: skip
    return RunConfig(
        game=game,
        # 200 iterations: about 100 minutes here in bfloat16; the learning rate reaches its
        # floor (1e-4) at about the last one.
        iterations=200,
        network=DEFAULT_NETWORKS[game],
        selfplay=SelfPlayConfig(games_per_iteration=128, simulations=160, temperature_moves=10),
        training=TrainingConfig(batch_size=256, steps_per_iteration=120, learning_rate=2e-3,
                                learning_rate_decay=0.985, window_generations=8,
                                value_target_search_weight=0.5),
        gating=GatingConfig(games=30, simulations=80, threshold=0.55, opening_moves=2),
        evaluation=EvaluationConfig(opponent="mcts:1000", games=20, simulations=200, every=5),
    )


SECTIONS = {"network": NetworkConfig, "selfplay": SelfPlayConfig,
            "training": TrainingConfig, "gating": GatingConfig,
            "evaluation": EvaluationConfig}


class ConfigError(UserError):
    """A configuration file with unknown keys or values of the wrong type."""


def to_toml(config: RunConfig) -> str:
    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        return repr(v)

    lines = ["# zeroplay run configuration (see README: 'Run directory')"]
    for f in fields(config):
        v = getattr(config, f.name)
        if not is_dataclass(v):
            lines.append(f"{f.name} = {value(v)}")
    for name in SECTIONS:
        lines.append(f"\n[{name}]")
        for key, v in asdict(getattr(config, name)).items():
            lines.append(f"{key} = {value(v)}")
    return "\n".join(lines) + "\n"


def _typed(cls, data: dict, where: str):
    known = {f.name: f for f in fields(cls)}
    out = {}
    for key, v in data.items():
        if key not in known:
            raise ConfigError(f"{where}: unknown setting {key!r}")
        default = getattr(cls(), key) if cls is not RunConfig else None
        if isinstance(default, bool) and not isinstance(v, bool):
            raise ConfigError(f"{where}.{key}: expected true or false")
        if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if default is not None and not isinstance(v, type(default)):
            raise ConfigError(f"{where}.{key}: expected {type(default).__name__}, got {v!r}")
        out[key] = v
    return out


def from_toml(text: str, game: str) -> RunConfig:
    """A configuration from TOML; unspecified settings take the game's defaults."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"not valid TOML: {error}") from None
    base = default_config(data.get("game", game))
    if data.get("game", game) != game:
        raise ConfigError(f"the configuration is for {data['game']}, not {game}")
    changes = {}
    for name, cls in SECTIONS.items():
        section = data.pop(name, {})
        if not isinstance(section, dict):
            raise ConfigError(f"[{name}] must be a table")
        changes[name] = replace(getattr(base, name), **_typed(cls, section, name))
    for key in ("iterations", "seed"):
        if key in data:
            v = data.pop(key)
            if not isinstance(v, int) or isinstance(v, bool):
                raise ConfigError(f"{key}: expected an integer")
            changes[key] = v
    data.pop("game", None)
    if data:
        raise ConfigError(f"unknown setting {next(iter(data))!r}")
    return replace(base, **changes)


def load_config_file(path: Path, game: str) -> RunConfig:
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ConfigError(f"{path}: {error.strerror}") from None
    return from_toml(text, game)
