"""Configuration files, read at start-up: TOML whose tables mirror the Config dataclasses, plus
an optional ``[autopilot]`` table for the autopilot's settings. An error names the file and the
key (:class:`~mavhexa.core.params.ConfigError`)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from mavhexa.core.autopilot.params import AutopilotSettings, Tree, vehicle_config
from mavhexa.core.params import Config, ConfigError


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of a TOML file; ConfigError names the file when it cannot be read or parsed."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"cannot read config {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def load_config(path: str | Path) -> Config:
    """Read a TOML file into a Config; errors name the file and the key."""
    data = read_toml(path)
    try:
        return Config.from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def load_tree(path: str | Path) -> Tree:
    """Read a TOML file: the Config tables plus an optional [autopilot] table."""
    data = read_toml(path)
    autopilot = data.pop("autopilot", {})
    try:
        return Tree(Config.from_dict(data, base=vehicle_config()), AutopilotSettings.from_dict(autopilot, "autopilot."))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None

