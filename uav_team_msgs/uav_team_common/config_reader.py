"""Strict reading of YAML configuration (scenarios, missions) with errors that explain.

Pure Python (no rclpy). A bad file is rejected with a message that names the
file, the key path and what was expected, e.g.::

    scenarios/bad.yaml: vehicles[2].position: expected a list of 3 finite numbers, got [0, nan, 100]
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

_MISSING = object()


class ConfigError(ValueError):
    """A configuration file is invalid; ``str(err)`` is ``file: key.path: reason``."""

    def __init__(self, file: str, path: str, reason: str) -> None:
        self.file = file
        self.path = path
        self.reason = reason
        where = f"{file}: {path}" if path else file
        super().__init__(f"{where}: {reason}")


def load_yaml(file: str | Path) -> Reader:
    """Parse a YAML file whose top level is a mapping; return a Reader on it."""
    name = str(file)
    try:
        text = Path(file).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(name, "", f"cannot read file ({exc.strerror or exc})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(name, "", f"malformed YAML{at}: {problem}") from exc
    if not isinstance(data, Mapping):
        raise ConfigError(name, "", f"expected a mapping at the top level, got {_kind(data)}")
    return Reader(data, name, "")


def _kind(v: Any) -> str:
    if v is None:
        return "nothing (null)"
    return f"{type(v).__name__} {v!r}" if not isinstance(v, (dict, list)) else type(v).__name__


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Reader:
    """A view of one mapping in a config file that reads typed, checked values."""

    def __init__(self, data: Mapping[str, Any], file: str, path: str) -> None:
        self._data = data
        self.file = file
        self.path = path
        self._used: set[str] = set()

    # -- plumbing --------------------------------------------------------------
    def _key_path(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, reason: str) -> ConfigError:
        """An error about `key` of this mapping (key "" = the mapping itself)."""
        return ConfigError(self.file, self._key_path(key) if key else self.path, reason)

    def has(self, key: str) -> bool:
        return key in self._data

    def _get(self, key: str, default: Any) -> Any:
        self._used.add(key)
        if key in self._data:
            return self._data[key]
        if default is _MISSING:
            raise self.error(key, "required key is missing")
        return default

    def done(self) -> None:
        """Reject keys that were never read (typos must not be ignored silently)."""
        extra = sorted(set(map(str, self._data)) - self._used)
        if extra:
            raise self.error(extra[0], f"unknown key (allowed: {', '.join(sorted(self._used))})")

    # -- typed getters ------------------------------------------------------------
    def float(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        min: float | None = None,
        max: float | None = None,
        unit: str = "",
    ) -> float:
        v = self._get(key, default)
        u = f" {unit}" if unit else ""
        if not _is_number(v):
            raise self.error(key, f"expected a number{u}, got {_kind(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"expected a finite number{u}, got {v}")
        if min is not None and v < min:
            raise self.error(key, f"must be >= {min}{u}, got {v}")
        if max is not None and v > max:
            raise self.error(key, f"must be <= {max}{u}, got {v}")
        return v

    def int(self, key: str, default: Any = _MISSING, *, min: int | None = None) -> int:
        v = self._get(key, default)
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.error(key, f"expected an integer, got {_kind(v)}")
        if min is not None and v < min:
            raise self.error(key, f"must be >= {min}, got {v}")
        return v

    def bool(self, key: str, default: Any = _MISSING) -> bool:
        v = self._get(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {_kind(v)}")
        return v

    def str(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] = ()) -> str:
        v = self._get(key, default)
        if not isinstance(v, str) or not v:
            raise self.error(key, f"expected a non-empty string, got {_kind(v)}")
        if choices and v not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {v!r}")
        return v

    def vector(self, key: str, n: int, default: Any = _MISSING, *, unit: str = "") -> tuple[float, ...]:
        v = self._get(key, default)
        u = f" ({unit})" if unit else ""
        ok = isinstance(v, (list, tuple)) and len(v) == n and all(_is_number(x) for x in v)
        if not ok or not all(math.isfinite(float(x)) for x in v):
            raise self.error(key, f"expected a list of {n} finite numbers{u}, got {v!r}")
        return tuple(float(x) for x in v)

    def str_list(self, key: str, default: Any = _MISSING) -> list[str]:
        v = self._get(key, default)
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise self.error(key, f"expected a list of non-empty strings, got {_kind(v)}")
        return list(v)

    def points(self, key: str, dim: int = 2, default: Any = _MISSING, *, min_len: int = 1, unit: str = "") -> list:
        """A list of points, each a list of `dim` finite numbers (e.g. a polygon's vertices)."""
        v = self._get(key, default)
        u = f" ({unit})" if unit else ""
        if not isinstance(v, list) or len(v) < min_len:
            raise self.error(key, f"expected a list of at least {min_len} points{u}, got {_kind(v)}")
        out = []
        for i, p in enumerate(v):
            ok = isinstance(p, (list, tuple)) and len(p) == dim and all(_is_number(x) for x in p)
            if not ok or not all(math.isfinite(float(x)) for x in p):
                raise self.error(f"{key}[{i}]", f"expected a list of {dim} finite numbers{u}, got {p!r}")
            out.append(tuple(float(x) for x in p))
        return out

    def entries(self, key: str, default: Any = _MISSING) -> list:
        """A list whose items are non-empty strings or mappings (returned as Readers)."""
        v = self._get(key, default)
        if not isinstance(v, list):
            raise self.error(key, f"expected a list, got {_kind(v)}")
        out: list = []
        for i, item in enumerate(v):
            p = f"{self._key_path(key)}[{i}]"
            if isinstance(item, Mapping):
                out.append(Reader(item, self.file, p))
            elif isinstance(item, str) and item:
                out.append(item)
            else:
                raise ConfigError(self.file, p, f"expected a name or a mapping, got {_kind(item)}")
        return out

    def section(self, key: str, default: Any = _MISSING) -> Reader:
        v = self._get(key, default)
        if not isinstance(v, Mapping):
            raise self.error(key, f"expected a mapping, got {_kind(v)}")
        return Reader(v, self.file, self._key_path(key))

    def sections(self, key: str, default: Any = _MISSING, *, min_len: int = 0) -> list[Reader]:
        v = self._get(key, default)
        if not isinstance(v, list):
            raise self.error(key, f"expected a list, got {_kind(v)}")
        if len(v) < min_len:
            raise self.error(key, f"expected at least {min_len} entries, got {len(v)}")
        out = []
        for i, item in enumerate(v):
            p = f"{self._key_path(key)}[{i}]"
            if not isinstance(item, Mapping):
                raise ConfigError(self.file, p, f"expected a mapping, got {_kind(item)}")
            out.append(Reader(item, self.file, p))
        return out
