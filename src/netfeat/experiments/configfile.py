"""TOML config files of the studies: read one with one-line errors, coerce a value to its default's type.

Shared by ``netfeat run`` (:mod:`~netfeat.experiments.casestudy.config`), ``netfeat sweep`` (:mod:`~netfeat.experiments.sweep.config`) and the
stream studies' ``--config`` tables (:mod:`~netfeat.experiments.stereo.cli`, :mod:`~netfeat.experiments.vio.cli`).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["read_toml", "typed_value"]


def read_toml(path: str | os.PathLike, what: str = "Config file") -> dict[str, Any]:
    """Parse a TOML file, or raise :class:`ConfigError` saying that ``what`` is missing or invalid."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{what} '{p}' does not exist.")
    try:
        return tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"'{p}' is not valid TOML: {exc}.") from None
    except RecursionError:  # tomllib parses nested arrays recursively: a 3,000-line traceback before
        raise ConfigError(f"'{p}' nests arrays or tables too deeply for a config (thousands of levels); "
                          "netfeat configs hold flat lists of values.") from None
    except OSError as exc:
        raise ConfigError(f"{what} '{p}' cannot be read: {exc.strerror or exc}.") from None


def typed_value(key: str, value: Any, default: Any) -> Any:
    """Coerce ``value`` to the type of ``default`` where that is lossless, else refuse naming ``key``."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"'{key}' must be true or false; got {value!r}.")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"'{key}' must be an integer; got {value!r}.")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"'{key}' must be a number; got {value!r}.")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"'{key}' must be a string; got {value!r}.")
        return value
    return value
