"""docs/CONFIG.md, generated from the configuration dataclasses so that it cannot drift:
every key of a self-play run (``zeroplay.learn.config``), of a policy-gradient run
(``zeroplay.pg.config``) and of an agent's search (``zeroplay.search.config.SearchConfig``), with
its defaults, its allowed range (the ``setting`` metadata that the configuration check
enforces) and its meaning (the comment above or beside the field in the source).

``python -m zeroplay.cli.configdoc`` rewrites docs/CONFIG.md; ``--check`` only says whether it
is current (exit status 1 when not). ``tests/test_docs.py`` fails when it is not.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import io
import sys
import textwrap
import tokenize
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from zeroplay.games import GAME_MODULES, get_game
from zeroplay.games.base import AgentDefaults
from zeroplay.search.config import ROLLOUT_SEARCH, SearchConfig
from zeroplay.util.choices import SEARCH_MODES

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "CONFIG.md"

# Fields whose source has no comment of their own (or a comment about something else, as
# NetworkConfig's bounds): their meaning here, which wins over the comment. A field with
# neither fails tests/test_docs.py, so a new setting cannot reach the reference undocumented.
MEANINGS: dict[str, str] = {
    "RunConfig.iterations": "iterations of the run (a resume with a larger `--iterations` goes on)",
    "RunConfig.seed": "the run's seed: the same seed makes the same run",
    "NetworkConfig.blocks": "residual blocks in the tower",
    "NetworkConfig.channels": "channels of each residual block",
    "NetworkConfig.value_hidden": "units of the value head's hidden layer",
    "SelfPlayConfig.games_per_iteration": "self-play games an iteration",
    "SelfPlayConfig.simulations": "search simulations a move in self-play",
    "SelfPlayConfig.c_puct": "PUCT's exploration constant",
    "SelfPlayConfig.fpu_reduction": "an unvisited child's Q: its parent's Q less this "
                                    "(first-play urgency)",
    "SelfPlayConfig.dirichlet_epsilon": "weight of the Dirichlet root noise (alpha = 10 / "
                                        "the game's typical number of legal moves)",
    "TrainingConfig.batch_size": "positions a training step",
    "TrainingConfig.steps_per_iteration": "training steps (AdamW) an iteration",
    "TrainingConfig.learning_rate": "the learning rate at iteration 1",
    "TrainingConfig.min_learning_rate": "the floor of the learning rate's decay",
    "GatingConfig.simulations": "search simulations a move in the gating match",
    "GatingConfig.opening_moves": "random moves that open each gating game (colour-swapped "
                                  "pairs share one)",
    "PGConfig.algo": "the method (`--algo`)",
    "PGConfig.game": "a board game, or `cartpole`",
    "PGConfig.seed": "the run's seed",
    "SearchConfig.simulations": "simulations a move",
    "SearchConfig.c_puct": "PUCT's exploration constant",
    "SearchConfig.fpu_value": "an unvisited child's Q (see `fpu_relative`)",
    "SearchConfig.fpu_relative": "`fpu_value` is added to the parent's Q (a reduction) "
                                 "rather than used as it is",
    "SearchConfig.dirichlet_alpha": "Dirichlet noise's alpha; none: 10 / the game's "
                                    "typical number of legal moves",
    "SearchConfig.virtual_loss": "the loss a leaf being evaluated counts, so that a tree's "
                                 "other leaves of the batch go elsewhere",
    "SearchConfig.c_visit": "Gumbel: sigma(q) = (c_visit + max visits) x c_scale x q",
    "SearchConfig.c_scale": "Gumbel: see `c_visit`",
    "PPOConfig.epsilon": "clip the probability ratio at 1 +- epsilon",
    "AlphaGoConfig.value_batch": "positions a value-regression step",
    "RunConfig.game": "the game (`--game`)",
    "SelfPlayConfig.cheap_simulations": "simulations of the cheap searches "
                                        "(`full_search_fraction` below 1)",
    "TrainingConfig.window_exponent": "the replay window's growth exponent (see "
                                      "`window_min_positions`)",
    "TrainingConfig.window_scale": "the replay window's growth scale (see "
                                   "`window_min_positions`)",
    "EvaluationConfig.ground_truth_positions": "the ground-truth check's first N positions "
                                               "(0: all; see `ground_truth_every`)",
    "UpdateConfig.games_per_update": "games played (all at once) behind one update",
    "UpdateConfig.learning_rate": "Adam's learning rate",
    "UpdateConfig.max_grad_norm": "gradients clipped to this norm",
    "UpdateConfig.weight_decay": "Adam's weight decay",
    "SearchConfig.reuse_tree": "keep the chosen move's subtree for the next move",
    "SearchConfig.max_considered_actions": "Gumbel: root moves sampled (m)",
}

# String settings: the values they take.
CHOICES: dict[str, str] = {
    "SelfPlayConfig.search": " or ".join(f"`{mode}`" for mode in SEARCH_MODES),
    "SearchConfig.search": " or ".join(f"`{mode}`" for mode in SEARCH_MODES),
    "UpdateConfig.baseline": "`none` or `value`",
    "EvaluationConfig.opponent": "an agent (`mcts:1000`, `random`, a checkpoint) or empty",
    "PGConfig.algo": "one of the methods",
    "PGConfig.game": "a game name or `cartpole`",
}


def field_comments(cls: type) -> dict[str, str]:
    """Each field of the dataclass ``cls`` mapped to the comment in its source: the comment
    lines just above the field and the comment at the end of its line, joined."""
    source = textwrap.dedent(inspect.getsource(cls))
    lines = source.splitlines()
    trailing: dict[int, str] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            row = token.start[0]
            if lines[row - 1].lstrip().startswith("#"):
                continue  # a comment line of its own: taken below, as a comment above
            trailing[row] = token.string.lstrip("#").strip()
    comments = {}
    body = ast.parse(source).body[0]
    for node in body.body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        above: list[str] = []
        row = node.lineno - 1
        while row >= 1 and lines[row - 1].lstrip().startswith("#"):
            above.insert(0, lines[row - 1].strip().lstrip("#").strip())
            row -= 1
        after = [trailing[r] for r in range(node.lineno, (node.end_lineno or node.lineno) + 1)
                 if r in trailing]
        text = " ".join(above + after).strip()
        if text:
            comments[node.target.id] = text
    return comments


def meaning(cls: type, name: str) -> str:
    text = MEANINGS.get(f"{cls.__name__}.{name}") or field_comments(cls).get(name, "")
    return text.replace("|", "\\|")


def allowed(cls: type, f: Any) -> str:
    key = f"{cls.__name__}.{f.name}"
    if key in CHOICES:
        return CHOICES[key]
    bounds = f.metadata.get("range")
    if bounds is not None:
        whole = f.type in ("int", int)
        low = None if bounds.low is None else \
            f"{'>' if bounds.open_low else '>='} {show(bounds.low, whole)}"
        high = None if bounds.high is None else \
            f"{'<' if bounds.open_high else '<='} {show(bounds.high, whole)}"
        kind = "a whole number" if whole else "a number"
        return f"{kind} {' and '.join(b for b in (low, high) if b)}".strip()
    if f.type in ("bool", bool):
        return "true or false"
    if f.type in ("float | None",):
        return "a number, or none"
    return "any"


def show(value: Any, whole: bool = False) -> str:
    """``value`` as the docs write it (``whole``: a float bound of an integer setting)."""
    if whole and isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "none"
    if isinstance(value, str):
        return f'`"{value}"`' if value else '`""`'
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, int) and value >= 10_000:
        return f"{value:,}"
    return str(value)


def undocumented() -> list[str]:
    """Fields with neither a source comment nor an entry in ``MEANINGS``."""
    missing = []
    for cls in _all_classes():
        for f in fields(cls):
            if f.name not in SECTION_FIELDS and not meaning(cls, f.name):
                missing.append(f"{cls.__name__}.{f.name}")
    return missing


SECTION_FIELDS = {"network", "selfplay", "training", "gating", "evaluation", "update", "ppo",
                  "trpo", "pool", "a3c", "alphago"}


def _all_classes() -> list[type]:
    from zeroplay.learn.config import SECTIONS, RunConfig
    from zeroplay.pg import config as pg

    return [RunConfig, *SECTIONS.values(), pg.PGConfig, *pg.SECTIONS.values(), SearchConfig,
            AgentDefaults]


def _top_level(cls: type) -> list[Any]:
    return [f for f in fields(cls) if f.name not in SECTION_FIELDS]


def _run_section() -> list[str]:
    from zeroplay.learn.config import SECTIONS, RunConfig, default_config

    defaults = {name: default_config(name) for name in GAME_MODULES}
    titles = list(GAME_MODULES)
    out = ["## `zeroplay selfplay`: a run's `config.toml`", "",
           "A new run takes its game's defaults; `--config FILE` (a TOML file of these keys, "
           "any subset) overrides them. Every numeric key is checked against its range before "
           "anything is written (one line naming the key, the value and what is allowed). "
           "Source: `zeroplay/learn/config.py`, the games' recipes (`games/*.toml`, read into "
           "`Game.run_defaults`).", ""]
    head = "| key | " + " | ".join(f"default: {t}" for t in titles) + " | allowed | meaning |"
    rule = "|---|" + "---|" * len(titles) + "---|---|"

    def rows(cls: type, prefix: str, values: list[Any]) -> list[str]:
        lines = []
        for f in (_top_level(cls) if cls is RunConfig else fields(cls)):
            if f.name == "game":
                continue
            cells = [show(getattr(v, f.name)) for v in values]
            lines.append(f"| `{prefix}{f.name}` | " + " | ".join(cells)
                         + f" | {allowed(cls, f)} | {meaning(cls, f.name)} |")
        return lines

    out += ["### Top level", "", head, rule,
            *rows(RunConfig, "", list(defaults.values())), ""]
    for section, cls in SECTIONS.items():
        out += [f"### `[{section}]`", "", head, rule,
                *rows(cls, "", [getattr(v, section) for v in defaults.values()]), ""]
    return out


def _pg_section() -> list[str]:
    from zeroplay.pg import config as pg

    base = pg.PGConfig(algo="reinforce", game="tictactoe")
    out = ["## `zeroplay pg`: a policy-gradient run's `config.toml`", "",
           "`--config FILE` (TOML) and `--set SECTION.KEY=VALUE` (repeatable) override these "
           "for a new run; each method then changes a few defaults (below). Source: "
           "`zeroplay/pg/config.py`.", "",
           "| key | default | allowed | meaning |", "|---|---|---|---|"]
    for f in _top_level(pg.PGConfig):
        value = "-" if f.default is MISSING else show(getattr(base, f.name))
        out.append(f"| `{f.name}` | {value} | {allowed(pg.PGConfig, f)} "
                   f"| {meaning(pg.PGConfig, f.name)} |")
    for section, cls in pg.SECTIONS.items():
        values = getattr(base, section)
        for f in fields(cls):
            out.append(f"| `{section}.{f.name}` | {show(getattr(values, f.name))} "
                       f"| {allowed(cls, f)} | {meaning(cls, f.name)} |")
    out += ["", "Each method's own defaults (`ALGORITHM_DEFAULTS`):", "",
            "| method | changes |", "|---|---|"]
    for algo, changes in pg.ALGORITHM_DEFAULTS.items():
        flat = []
        for key, value in changes.items():
            if isinstance(value, dict):
                flat += [f"`{key}.{k}` = {show(v)}" for k, v in value.items()]
            else:
                flat.append(f"`{key}` = {show(value)}")
        out.append(f"| `{algo}` | {', '.join(flat)} |")
    return [*out, ""]


def _search_section() -> list[str]:
    network = SearchConfig()
    out = ["## An agent's search (`SearchConfig`)", "",
           "What a checkpoint agent (PUCT guided by the network) and a `mcts:N` agent (random "
           "playouts) search with. The commands set `simulations` (`--sims`, `mcts:N`) and "
           "`search` (`--search`); `benchmarks/connect4_strength.py --search-option KEY=VALUE` "
           "sets any of them. Self-play's search takes its settings from `[selfplay]` above. "
           "Source: `zeroplay/search/config.py`.", "",
           "| key | checkpoint agents | `mcts:N` agents | allowed | meaning |",
           "|---|---|---|---|---|"]
    for f in fields(SearchConfig):
        out.append(f"| `{f.name}` | {show(getattr(network, f.name))} "
                   f"| {show(getattr(ROLLOUT_SEARCH, f.name))} | {allowed(SearchConfig, f)} "
                   f"| {meaning(SearchConfig, f.name)} |")
    out += ["", "Each game's `agent_defaults` (`games/*.py`), which `--sims`, "
            "`--rollout-weight` and `--opening-moves` override:", "",
            "| key | " + " | ".join(f"default: {name}" for name in GAME_MODULES)
            + " | meaning |", "|---|" + "---|" * len(GAME_MODULES) + "---|"]
    for f in fields(AgentDefaults):
        cells = [show(getattr(get_game(name).agent_defaults, f.name)) for name in GAME_MODULES]
        out.append(f"| `{f.name}` | " + " | ".join(cells)
                   + f" | {meaning(AgentDefaults, f.name)} |")
    return [*out, ""]


def config_reference() -> str:
    """The text of docs/CONFIG.md."""
    lines = ["# Configuration reference", "",
             "<!-- Generated by `python -m zeroplay.cli.configdoc` from the configuration "
             "dataclasses; do not edit by hand (tests/test_docs.py fails when this file "
             "differs from what it gives). -->", "",
             "Ranges are those the configuration check enforces; \"a whole number >= 1\" "
             "means an integer of at least 1. Meanings are the source's comments.", ""]
    lines += _run_section() + _pg_section() + _search_section()
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m zeroplay.cli.configdoc",
                                     description="Write docs/CONFIG.md from the config "
                                                 "dataclasses.")
    parser.add_argument("--check", action="store_true",
                        help="only say whether docs/CONFIG.md is current (exit 1 if not)")
    parser.add_argument("--out", type=Path, default=DOC_PATH, help="where to write it")
    args = parser.parse_args(argv)
    text = config_reference()
    if args.check:
        current = args.out.is_file() and args.out.read_text() == text
        state = "current" if current else "out of date: run python -m zeroplay.cli.configdoc"
        print(f"{args.out}: {state}")
        return 0 if current else 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
