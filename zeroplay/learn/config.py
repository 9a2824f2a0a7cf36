"""The configuration of a self-play run: typed dataclasses, stored as TOML in the run folder
(read, checked and written by ``zeroplay.learn.settings_file``, as ``zeroplay pg``'s is)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from zeroplay.learn import settings_file
from zeroplay.learn.settings_file import ConfigError, apply_sections
from zeroplay.learn.settings_file import typed_settings as typed_settings  # for the benchmarks
from zeroplay.net.network import NetworkConfig
from zeroplay.util.choices import SEARCH_MODES
from zeroplay.util.errors import UserError
from zeroplay.util.settings import setting

HEADER = "zeroplay run configuration (see README: 'Training: the run directory')"


@dataclass(frozen=True)
class SelfPlayConfig:
    games_per_iteration: int = setting(64, 1)
    # Game slots searched together (one network call a batch of their leaves); a slot whose
    # game ends starts the next at once. 0: all the iteration's games at once (lock-step).
    parallel_games: int = setting(0, 0)
    simulations: int = setting(100, 1)
    # Playout-cap randomisation (KataGo; Wu 2019): this share of moves gets the full search
    # (with root noise) and becomes a training sample; the others get a cheap search of
    # cheap_simulations, without noise, and are played but not recorded. 1: every move full.
    full_search_fraction: float = setting(1.0, 0, 1, open_low=True)
    cheap_simulations: int = setting(32, 1)
    c_puct: float = setting(1.5, 0, open_low=True)
    fpu_reduction: float = setting(0.25, 0, 2)
    dirichlet_epsilon: float = setting(0.25, 0, 1)
    # sample moves by visit counts for this many plies, then play the best
    temperature_moves: int = setting(8, 0)
    # Share of moves played uniformly at random (the position's search target is still
    # recorded): reaches positions that good play never visits, which the raw policy must
    # also handle. The positions before a random move learn their search value, not the
    # outcome the random move may have spoilt.
    random_move_fraction: float = setting(0.0, 0, 1, open_high=True)
    # Each game starts after a random number of random moves, drawn uniformly from 0 to
    # this (none ends the game; they are neither searched nor recorded): the positions that
    # weaker play reaches, such as the Pons test sets' openings, become training positions,
    # and since every recorded move is searched no outcome is spoilt by a random one.
    random_opening_moves: int = setting(0, 0)
    # Share of each iteration's games that start, instead of from the opening, from a
    # position of the newest games the learner holds, drawn in proportion to the squared
    # error of the network's value on it (Go-Exploit's restarts, aimed where the network
    # misjudges: zeroplay.learn.restarts). 0: every game from the opening.
    restart_fraction: float = setting(0.0, 0, 1)
    # Network outputs kept for positions met again (transpositions, shared openings, mirror
    # images): slots of the evaluation cache, 40 bytes each for Connect Four; 0 = no cache.
    cache_entries: int = setting(1 << 18, 0, 1 << 26)
    # Where the search proved the root won or drawn, the policy target keeps only the moves
    # proven to hold that result (the MCTS-solver's exact knowledge; visits stay their
    # weights). Off: the visits (or Gumbel's improved policy) as they are.
    proven_targets: bool = True
    resign_threshold: float = setting(-1.0, -1, 1)  # resign below this root value; -1 never
    no_resign_fraction: float = setting(0.2, 0, 1)  # games that never resign (false ones)
    # "puct" or "gumbel" (zeroplay.search.action_selection), for self-play, gating and
    # evaluation searches. Gumbel self-play records the improved policy as the policy target
    # and mixes no Dirichlet noise (the Gumbel draw explores); temperature_moves then does
    # nothing.
    search: str = "puct"
    max_considered_actions: int = setting(16, 1)  # Gumbel: root moves sampled
    # Gumbel: scale of the root's Gumbel draw in self-play (exploration); agents that play
    # to win (gating, evaluation, arena) use 0.
    gumbel_scale: float = setting(1.0, 0, 10)
    # KataGo's forced playouts with policy-target pruning (Wu 2019), k: each root move of a
    # full search gets at least sqrt(k * noised prior * visits) visits, and the policy target
    # leaves out those the move's search result did not earn (zeroplay.search.config). 0: off.
    forced_playouts: float = setting(0.0, 0, 10)


@dataclass(frozen=True)
class TrainingConfig:
    batch_size: int = setting(256, 1, 65536)
    steps_per_iteration: int = setting(100, 1)
    learning_rate: float = setting(2e-3, 0, 10, open_low=True)
    learning_rate_decay: float = setting(1.0, 0, 1, open_low=True)  # factor per iteration
    min_learning_rate: float = setting(1e-4, 0, 10)
    # N > 0: a cosine from learning_rate down to min_learning_rate over iterations 1..N
    # (then the minimum; learning_rate_decay is unused): the last networks settle instead of
    # jittering at a still-large rate. 0: exponential decay by learning_rate_decay.
    cosine_iterations: int = setting(0, 0)
    # AdamW's decoupled decay: each step shrinks the weights by learning_rate x this
    # (2e-5 at 2e-3: what AlphaZero's L2 of 1e-4 does under SGD at a learning rate of 0.1).
    weight_decay: float = setting(1e-2, 0, 1, open_high=True)
    # Replay window (KataGo's): every position up to window_min_positions (c); beyond, c x
    # (1 + window_scale x ((N / c) ** window_exponent - 1) / window_exponent) of the N
    # generated so far. Whole iterations leave, oldest first.
    window_min_positions: int = setting(20_000, 1)
    window_exponent: float = setting(0.75, 0, 1, open_low=True)
    window_scale: float = setting(0.4, 0, 10, open_low=True)
    window_generations: int = setting(0, 0)  # and no older than this many iterations (0: any)
    # Every N-th game of an iteration is held out of training; the losses on those of the
    # last 4 iterations are logged (over-fitting shows as a gap). 0: none held out; 1 (all
    # held out) is refused by validate.
    held_out_every: int = setting(20, 0)
    # Value target = (1 - w) * final outcome + w * root search value. The outcome is exact
    # but noisy (one game; exploration moves late in it); the search value is less noisy
    # and exact where the solver proved the root.
    value_target_search_weight: float = setting(0.0, 0, 1)
    # Above 0: the generation's network (the one that plays, is evaluated and is saved) is
    # an exponential moving average of the trained weights with this decay a step
    # (zeroplay.learn.averaging; 0.995: about the last 200 steps); training goes on from the
    # trained weights. 0: the trained weights themselves.
    weight_average: float = setting(0.0, 0, 1, open_high=True)
    augment: bool = True  # a random board symmetry for every sample
    # Reanalysis (zeroplay.learn.reanalyse): before each iteration's games, this many
    # positions drawn from the window are searched again with the newest network, as
    # self-play searches, and take that search's policy target and search value. 0: none.
    reanalyse_positions: int = setting(0, 0)
    # The moves-left head's loss (mean squared error in shares of the game's longest length)
    # counts this many times in the loss; used only by a network with the head
    # (network.moves_left_hidden).
    moves_left_weight: float = setting(1.0, 0, 100)


@dataclass(frozen=True)
class GatingConfig:
    games: int = setting(40, 0)  # 0: no gating match (always_promote must be on)
    simulations: int = setting(100, 1)
    threshold: float = setting(0.55, 0, 1)  # promote when the new network scores this
    always_promote: bool = False  # AlphaZero style: every new network becomes the best
    opening_moves: int = setting(2, 0)


@dataclass(frozen=True)
class EvaluationConfig:
    """A match against a fixed opponent every few iterations: strength over generations on
    one scale (the gating Elo is chained, and inflates)."""

    opponent: str = ""  # an agent spec, e.g. "mcts:1000"; empty: no evaluation
    games: int = setting(20, 0)  # 0: no evaluation
    simulations: int = setting(200, 1)  # of the network under test
    every: int = setting(5, 1)  # iterations
    # The raw network's mistake rate against perfect play on the game's labelled positions
    # (``zeroplay eval``'s default set; one batched network call): every N iterations (0:
    # never), on the first ``ground_truth_positions`` of the set (0: all of it).
    ground_truth_every: int = setting(1, 0)
    ground_truth_positions: int = setting(0, 0)


@dataclass(frozen=True)
class RunConfig:
    game: str
    iterations: int = setting(20, 1)
    # M > 0: a time budget. The run also stops at its first commit past M minutes of its own
    # time (wall_seconds), and the learning rate's schedule advances by whichever share is
    # further along, of the iterations or of the minutes, so that a machine too slow for
    # every iteration still ends on the schedule's last rates (the run then depends on the
    # machine's speed, not on its seed alone). 0: iterations alone.
    budget_minutes: float = setting(0.0, 0, 100_000)
    seed: int = setting(0, 0)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    selfplay: SelfPlayConfig = field(default_factory=SelfPlayConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    gating: GatingConfig = field(default_factory=GatingConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)


def default_config(game: str) -> RunConfig:
    """The committed default configuration for ``game``: the dataclasses' defaults under the
    game's own ``run_defaults`` (declared in its module)."""
    from zeroplay.games import get_game

    return _apply(RunConfig(game=game), dict(get_game(game).run_defaults), "the defaults")


SECTIONS = {"network": NetworkConfig, "selfplay": SelfPlayConfig,
            "training": TrainingConfig, "gating": GatingConfig,
            "evaluation": EvaluationConfig}


def to_toml(config: RunConfig) -> str:
    return settings_file.to_toml(config, SECTIONS, HEADER)


def _apply(base: RunConfig, data: dict, where: str) -> RunConfig:
    """``base`` with the settings in ``data`` (TOML-shaped: top-level keys and sections),
    each checked for its name and type."""
    changes, data = apply_sections(base, data, SECTIONS, where)
    data.pop("game", None)
    settings_file.refuse_unknown(data, where)
    return replace(base, **changes)


def from_toml(text: str, game: str) -> RunConfig:
    """A configuration from TOML; unspecified settings take the game's defaults."""
    data = settings_file.parse_toml(text)
    if data.get("game", game) != game:
        raise ConfigError(f"the configuration is for {data['game']}, not {game}")
    return validate(_apply(default_config(game), data, "configuration"))


def validate(config: RunConfig) -> RunConfig:
    """Check every setting against its range, and that the searches it asks for fit in
    memory, before any work starts; ``ConfigError`` names the first offence."""
    from zeroplay.games import get_game
    from zeroplay.search.searcher import check_tree_fits

    settings_file.check_all_ranges(config, SECTIONS)
    if config.selfplay.search not in SEARCH_MODES:
        raise ConfigError(f"[selfplay] search = {config.selfplay.search!r}: expected one of "
                          f"{', '.join(SEARCH_MODES)}")
    if config.gating.games == 0 and not config.gating.always_promote:
        raise ConfigError("[gating] games = 0: no match to decide promotion by; set "
                          "always_promote = true, or play games")
    if config.training.held_out_every == 1:
        # Every game's index is 0 modulo 1: all games held out, none trained on (NaN losses).
        # From 2 on, game 0 of each iteration is trained on.
        raise ConfigError("[training] held_out_every = 1: expected 0 (none held out) or a "
                          "whole number >= 2 (1 holds out every game, leaving none to train on)")
    sp = config.selfplay
    if sp.full_search_fraction < 1 and sp.cheap_simulations > sp.simulations:
        raise ConfigError(f"[selfplay] cheap_simulations = {sp.cheap_simulations}: expected "
                          f"at most simulations ({sp.simulations})")
    game = get_game(config.game)
    for section, key, moves in (("gating", "opening_moves", config.gating.opening_moves),
                                ("selfplay", "random_opening_moves", sp.random_opening_moves)):
        if moves >= game.max_game_length:
            raise ConfigError(f"[{section}] {key} = {moves}: expected fewer than the "
                              f"{game.max_game_length} moves of a game")
    slots = config.selfplay.parallel_games or config.selfplay.games_per_iteration
    searches = [("selfplay", slots, config.selfplay.simulations),
                ("gating", config.gating.games, config.gating.simulations)]
    if config.evaluation.opponent and config.evaluation.games:
        searches.append(("evaluation", config.evaluation.games, config.evaluation.simulations))
    for section, games, simulations in searches:
        try:
            check_tree_fits(games, simulations, game.num_actions, reuse=True)
        except UserError as error:
            raise ConfigError(f"[{section}] games and simulations: {error}") from None
    return config


def load_config_file(path: Path, game: str) -> RunConfig:
    text = settings_file.read_text(path)
    try:
        return from_toml(text, game)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
