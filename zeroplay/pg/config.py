"""The configuration of a policy-gradient run: typed dataclasses with checked ranges, stored
as TOML in the run folder (``config.toml``), like ``zeroplay.learn.config`` for self-play and
through the same loader (``zeroplay.learn.settings_file``)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from zeroplay.learn import settings_file
from zeroplay.net.network import NetworkConfig
from zeroplay.util.errors import UserError
from zeroplay.util.settings import setting

ALGORITHMS = ("reinforce", "a2c", "a3c", "ppo", "trpo", "alphago")
BASELINES = ("none", "value")


class PGConfigError(UserError):
    """A policy-gradient configuration with an unknown key, a wrong type or a bad value."""


@dataclass(frozen=True)
class UpdateConfig:
    """What every algorithm shares: the batch of games behind one update and the loss."""

    games_per_update: int = setting(128, 1, 65536)
    learning_rate: float = setting(3e-3, 0, 10, open_low=True)
    entropy_beta: float = setting(0.03, 0, 10)  # weight of the entropy bonus beta * H(pi)
    value_coef: float = setting(0.5, 0, 100)  # weight of the value loss (the critic)
    # Discount. Below 1 a sooner win is worth more than a later one (and a later loss less
    # bad than a sooner one): the signal that teaches taking wins and blocking them.
    gamma: float = setting(0.9, 0, 1)
    gae_lambda: float = setting(0.9, 0, 1)  # a2c / a3c / ppo / trpo advantages: GAE(lambda)
    baseline: str = "value"  # reinforce: "none" (plain returns) or "value" (G_t - V(s_t))
    # Advantages scaled to unit standard deviation per batch (and centred where there is a
    # baseline): the step size stops depending on the scale of the returns.
    normalize_advantages: bool = True
    max_grad_norm: float = setting(1.0, 0, open_low=True)
    weight_decay: float = setting(1e-4, 0, 1, open_high=True)
    # Every player sees each position through a random board symmetry (and moves through
    # it): the learner meets every orientation of what it plays, and stays on-policy.
    symmetries: bool = True
    # After each update the BatchNorm statistics move this share toward the batch's (0: set
    # to the batch's each time).
    batchnorm_momentum: float = setting(0.1, 0, 1)


@dataclass(frozen=True)
class PPOConfig:
    epsilon: float = setting(0.2, 0, 1, open_low=True, open_high=True)  # clip at 1 +- eps
    epochs: int = setting(4, 1, 100)  # passes over each batch
    minibatch: int = setting(256, 1, 1 << 20)  # positions per gradient step


@dataclass(frozen=True)
class TRPOConfig:
    max_kl: float = setting(0.01, 0, 10, open_low=True)  # mean KL(old || new) a step allows
    cg_iterations: int = setting(10, 1, 200)  # conjugate-gradient steps for F^-1 g
    damping: float = setting(0.1, 0, 10)  # F + damping * I: keeps CG well posed
    backtracks: int = setting(10, 1, 50)  # line search halvings
    value_steps: int = setting(5, 0, 1000)  # Adam steps on the value head after each step


@dataclass(frozen=True)
class PoolConfig:
    """The opponents of two-player games: the learner's past selves (AlphaGo's RL stage)."""

    size: int = setting(10, 0, 1000)  # past snapshots kept (0: pure self-play)
    every: int = setting(10, 1)  # a snapshot joins the pool every N updates
    # Share of the opponents' moves played uniformly at random: the learner meets positions
    # that its own pool never plays into (and learns to punish weak moves).
    random_moves: float = setting(0.1, 0, 1)
    # Each game starts after a uniform count in 0..N of uniformly random moves: the learner
    # meets positions that no policy of its pool plays into (0: every game from the start).
    random_opening: int = setting(0, 0, 1000)


@dataclass(frozen=True)
class EvaluationConfig:
    every: int = setting(25, 1)  # updates between evaluations (and saves)
    random_games: int = setting(200, 0)  # raw policy against random (0: none)
    perfect_games: int = setting(20, 0)  # raw policy against perfect play (tic-tac-toe)


@dataclass(frozen=True)
class A3CConfig:
    actors: int = setting(2, 1, 64)  # actor processes, each with its own network copy
    games_per_gradient: int = setting(32, 1, 65536)  # an actor's games behind one gradient


@dataclass(frozen=True)
class AlphaGoConfig:
    """The 2016 recipe on top of reinforce: RL policy, then a value network on its games."""

    rl_iterations: int = setting(300, 1)  # reinforce updates against the pool
    value_games: int = setting(4000, 1)  # RL policy self-play games, one position from each
    value_steps: int = setting(600, 1)  # Adam steps regressing the value head
    value_batch: int = setting(256, 1)


@dataclass(frozen=True)
class PGConfig:
    algo: str
    game: str  # a board game, or "cartpole"
    iterations: int = setting(400, 1)  # updates (the gradient steps' batches)
    seed: int = setting(0, 0)
    network: NetworkConfig = field(
        default_factory=lambda: NetworkConfig(blocks=1, channels=32, value_hidden=32))
    update: UpdateConfig = field(default_factory=UpdateConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    trpo: TRPOConfig = field(default_factory=TRPOConfig)
    pool: PoolConfig = field(default_factory=PoolConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    a3c: A3CConfig = field(default_factory=A3CConfig)
    alphago: AlphaGoConfig = field(default_factory=AlphaGoConfig)


SECTIONS: dict[str, type] = {"network": NetworkConfig, "update": UpdateConfig,
                             "ppo": PPOConfig, "trpo": TRPOConfig, "pool": PoolConfig,
                             "evaluation": EvaluationConfig, "a3c": A3CConfig,
                             "alphago": AlphaGoConfig}

def read_recipes(path: Path | None) -> dict[str, dict]:
    """A recipe file's tables, by method (``games/<name>.pg.toml``, CartPole's
    ``zeroplay/pg/cartpole.toml``): ``{}`` without a file; a ``PGConfigError`` naming the file
    if it is not TOML or has a table for no method."""
    if path is None or not Path(path).is_file():
        return {}
    data = settings_file.parse_toml(settings_file.read_text(path, PGConfigError),
                                    PGConfigError, str(path))
    for name, table in data.items():
        if name not in ALGORITHMS:
            raise PGConfigError(f"{path}: unknown method [{name}] (expected one of "
                                f"{', '.join(ALGORITHMS)})")
        if not isinstance(table, dict):
            raise PGConfigError(f"{path}: {name} must be a table ([{name}])")
    return data


def recipe_config(algo: str, game: str, recipes: dict[str, dict], where: str) -> PGConfig:
    """``PGConfig``'s defaults under ``recipes[algo]`` (none: the defaults), type- and
    range-checked; a bad value is one ``PGConfigError`` line naming ``where`` (the file),
    the method and the key."""
    try:
        return validate(apply_settings(PGConfig(algo=algo, game=game), recipes.get(algo, {}),
                                       "the table"))
    except PGConfigError as error:
        raise PGConfigError(f"{where} [{algo}]: {str(error).removeprefix('the table: ')}"
                            ) from None


def default_config(algo: str, game: str) -> PGConfig:
    """The committed defaults for ``algo`` on ``game``: its table in the game's recipe file
    (``Game.pg_recipes``), over ``PGConfig``'s defaults."""
    if algo not in ALGORITHMS:
        raise PGConfigError(f"algo {algo!r}: expected one of {', '.join(ALGORITHMS)}")
    from zeroplay.games import get_game

    try:
        path = get_game(game).pg_recipes
    except ValueError as error:
        raise PGConfigError(str(error)) from None
    return recipe_config(algo, game, read_recipes(path), str(path))


def typed(cls: type, data: dict, where: str) -> dict:
    """``data``'s values checked against the types of ``cls``'s defaults (the check of
    ``zeroplay selfplay``'s configuration files), as ``PGConfigError``."""
    return settings_file.typed_settings(cls, data, where, PGConfigError)


def apply_settings(base: PGConfig, data: dict, where: str) -> PGConfig:
    """``base`` with the TOML-shaped ``data`` (top-level keys and sections) applied."""
    changes, data = settings_file.apply_sections(base, data, SECTIONS, where, PGConfigError)
    for key in ("algo", "game"):
        if key in data and data.pop(key) != getattr(base, key):
            raise PGConfigError(f"{where}: {key} cannot change (it is {getattr(base, key)!r})")
    settings_file.refuse_unknown(data, where, PGConfigError)
    return replace(base, **changes)


def parse_assignment(text: str) -> dict:
    """``--set`` text ``section.key=value`` (or ``key=value``) as TOML-shaped data."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise PGConfigError(f"--set {text!r}: expected SECTION.KEY=VALUE, e.g. ppo.epsilon=0.1")
    try:
        parsed = tomllib.loads(f"x = {value.strip()}")["x"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()  # a bare word: a string
    keys = name.strip().split(".")
    if len(keys) > 2:
        raise PGConfigError(f"--set {text!r}: expected SECTION.KEY=VALUE")
    return {keys[0]: {keys[1]: parsed}} if len(keys) == 2 else {keys[0]: parsed}


def validate(config: PGConfig) -> PGConfig:
    """Every setting within its range and every choice known; ``PGConfigError`` names the
    first offence."""
    settings_file.check_all_ranges(config, SECTIONS, PGConfigError)
    if config.algo not in ALGORITHMS:
        raise PGConfigError(f"algo {config.algo!r}: expected one of {', '.join(ALGORITHMS)}")
    if config.update.baseline not in BASELINES:
        raise PGConfigError(f"[update] baseline = {config.update.baseline!r}: expected one of "
                            f"{', '.join(BASELINES)}")
    if config.network.moves_left_hidden:
        raise PGConfigError("[network] moves_left_hidden: the policy-gradient learners train "
                            "no moves-left head; leave it at 0")
    return config


def to_toml(config: PGConfig) -> str:
    return settings_file.to_toml(config, SECTIONS, "zeroplay pg run configuration (see README: "
                                 "'zeroplay pg')")


def from_toml(text: str, where: str = "configuration") -> PGConfig:
    """A configuration from TOML (``algo`` and ``game`` required; the rest default)."""
    data = settings_file.parse_toml(text, PGConfigError, where)
    algo, game = data.get("algo"), data.get("game")
    if not isinstance(algo, str) or not isinstance(game, str):
        raise PGConfigError(f"{where}: needs algo and game")
    return validate(apply_settings(default_config(algo, game), data, where))


def load_config_file(path: Path) -> dict:
    """A TOML file's settings (TOML-shaped data), for a new run."""
    return settings_file.parse_toml(settings_file.read_text(path, PGConfigError),
                                    PGConfigError, str(path))
