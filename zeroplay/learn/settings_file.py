"""A run configuration as a TOML file, for ``zeroplay selfplay`` (``zeroplay.learn.config``)
and ``zeroplay pg`` (``zeroplay.pg.config``) alike: a frozen dataclass whose sections are
dataclasses too, read with every name and type checked (an unknown key or section is one
line naming it), checked against the ranges its fields declare (``zeroplay.util.settings``)
and written back as TOML. Each caller passes its own error class, so its messages and
exception types stay its own; what a section means is the caller's business."""

from __future__ import annotations

import tomllib
from dataclasses import MISSING, Field, asdict, fields, replace
from pathlib import Path
from typing import Any

from zeroplay.util.errors import UserError
from zeroplay.util.settings import SettingError, check_ranges

# The top-level settings a run may have besides its sections (each where its dataclass has
# the field): whole numbers, but a number wherever the field's default is a float.
TOP_LEVEL_SETTINGS = ("iterations", "seed", "budget_minutes")


class ConfigError(UserError):
    """A configuration file with unknown keys or values of the wrong type."""


def parse_toml(text: str, error: type[UserError] = ConfigError, where: str = "") -> dict:
    """TOML text as data; a one-line ``error`` (prefixed ``where: `` when given) if it is
    not TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as problem:
        prefix = f"{where}: " if where else ""
        raise error(f"{prefix}not valid TOML: {problem}") from None


def read_text(path: Path, error: type[UserError] = ConfigError) -> str:
    """A configuration file's text; a one-line ``error`` naming it if it cannot be read."""
    try:
        return Path(path).read_text()
    except OSError as problem:
        raise error(f"{path}: {problem.strerror}") from None


def _default(f: Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return None  # a required field: any type


def typed_settings(cls: type, data: dict, where: str,
                   error: type[UserError] = ConfigError) -> dict:
    """``data``'s settings checked against the dataclass ``cls``: an unknown name or a value
    of the wrong type raises ``error`` naming ``where``; an integer given for a float
    setting becomes a float."""
    known = {f.name: f for f in fields(cls)}
    out = {}
    for key, v in data.items():
        if key not in known:
            raise error(f"{where}: unknown setting {key!r}")
        default = _default(known[key])
        if isinstance(default, bool) and not isinstance(v, bool):
            raise error(f"{where}.{key}: expected true or false")
        if isinstance(default, float) and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if default is not None and not isinstance(v, type(default)):
            raise error(f"{where}.{key}: expected {type(default).__name__}, got {v!r}")
        out[key] = v
    return out


def apply_sections(base: Any, data: dict, sections: dict[str, type], where: str,
                   error: type[UserError] = ConfigError) -> tuple[dict, dict]:
    """The changes to ``base`` (a frozen dataclass with ``sections`` and some of
    ``TOP_LEVEL_SETTINGS``) that TOML-shaped ``data`` asks for, each name and type checked
    (``error``), and what of ``data`` is left for the caller to check."""
    data = dict(data)
    changes: dict = {}
    for name, cls in sections.items():
        section = data.pop(name, {})
        if not isinstance(section, dict):
            raise error(f"[{name}] must be a table")
        changes[name] = replace(getattr(base, name), **typed_settings(cls, section, name, error))
    for key in TOP_LEVEL_SETTINGS:
        if key in data and hasattr(base, key):
            v = data.pop(key)
            number = isinstance(getattr(base, key), float)
            if not isinstance(v, int | float if number else int) or isinstance(v, bool):
                raise error(f"{key}: expected {'a number' if number else 'an integer'}, "
                            f"got {v!r}")
            changes[key] = float(v) if number else v
    return changes, data


def refuse_unknown(data: dict, where: str, error: type[UserError] = ConfigError) -> None:
    """A one-line ``error`` naming the first setting left in ``data`` (none is known)."""
    if data:
        raise error(f"{where}: unknown setting {next(iter(data))!r}")


def check_all_ranges(config: Any, sections: dict[str, type],
                     error: type[UserError] = ConfigError) -> None:
    """Every top-level setting and every section's within its declared range; ``error``
    names the first that is not (e.g. ``[training] batch_size = 0: expected ...``)."""
    try:
        check_ranges(config, "")
        for name in sections:
            check_ranges(getattr(config, name), f"[{name}] ")
    except SettingError as problem:
        raise error(str(problem)) from None


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return f'"{v}"' if isinstance(v, str) else repr(v)


def to_toml(config: Any, sections: dict[str, type], header: str) -> str:
    """``config`` as TOML under the comment ``header``: its top-level settings, then one
    table per section, in the order of ``sections``."""
    lines = [f"# {header}"]
    lines += [f"{f.name} = {_toml_value(getattr(config, f.name))}" for f in fields(config)
              if f.name not in sections]
    for name in sections:
        lines.append(f"\n[{name}]")
        lines += [f"{key} = {_toml_value(v)}" for key, v in asdict(getattr(config, name)).items()]
    return "\n".join(lines) + "\n"
