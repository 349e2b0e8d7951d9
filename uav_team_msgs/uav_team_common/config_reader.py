"""Strict reading of YAML configuration (scenarios, missions) with errors that explain.

Pure Python (no rclpy). A bad file is rejected with a message that names the
file, the key path and what was expected, e.g.::

    scenarios/bad.yaml: vehicles[2].position: expected a list of 3 finite numbers, got [0, nan, 100]

Hostile files are bounded before they are parsed (`Limits`): only regular files,
at most `max_bytes`, nesting at most `max_depth`, at most `max_nodes` nodes with
every alias expanded (a YAML "billion laughs" anchor bomb is refused, not built),
no recursive aliases, no duplicate keys (YAML says they are an error; PyYAML
keeps the last). An error quotes at most a short excerpt of a value.
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

_MISSING = object()
_EXCERPT = 80  # characters of a value quoted in an error


@dataclass(frozen=True)
class Limits:
    """What a configuration file may be (generous for any real scenario or mission)."""

    max_bytes: int = 1_000_000
    max_depth: int = 32
    max_nodes: int = 200_000  # with every alias expanded
    max_scalar: int = 10_000  # characters of one scalar


LIMITS = Limits()


def _excerpt(v: Any, limit: int = _EXCERPT) -> str:
    """repr(v), cut to `limit` characters without building the repr of a huge structure."""
    if isinstance(v, Mapping):
        v = dict(list(v.items())[:8])
        text = repr(v)
    elif isinstance(v, (list, tuple)):
        text = repr(type(v)(v[:16]))
    elif isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 200:
        text = f"<integer of {len(str(v)) if v.bit_length() < 13000 else 'thousands of'} digits>"
    else:
        text = repr(v if not isinstance(v, str) else v[: 4 * limit])
    text = "".join(c if c.isprintable() else "?" for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark, "found an unhashable key", key_node.start_mark
            ) from None
        if key in out:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"duplicate key {_excerpt(key)} (first given above)",
                key_node.start_mark,
            )
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _check_shape(name: str, text: str, limits: Limits) -> None:
    """Depth, expanded size, aliases and scalar lengths, from the event stream (linear, no recursion)."""
    stack: list[list] = []  # per open collection: [anchor, expanded node count]
    sizes: dict[str, int] = {}
    total = 0
    open_anchors: set[str] = set()
    try:
        for ev in yaml.parse(text, Loader=yaml.SafeLoader):
            add = 0
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                stack.append([ev.anchor, 1])
                if ev.anchor:
                    open_anchors.add(ev.anchor)
                if len(stack) > limits.max_depth:
                    raise ConfigError(
                        name, "", f"nesting deeper than {limits.max_depth} levels (line {ev.start_mark.line + 1})"
                    )
                continue
            if isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                anchor, n = stack.pop()
                if anchor:
                    sizes[anchor] = n
                    open_anchors.discard(anchor)
                add = n
            elif isinstance(ev, yaml.ScalarEvent):
                if len(ev.value) > limits.max_scalar:
                    raise ConfigError(
                        name,
                        "",
                        f"a value of {len(ev.value)} characters (line {ev.start_mark.line + 1}; limit {limits.max_scalar})",
                    )
                add = 1
                if ev.anchor:
                    sizes[ev.anchor] = 1
            elif isinstance(ev, yaml.AliasEvent):
                if ev.anchor in open_anchors:
                    raise ConfigError(
                        name, "", f"recursive alias *{_excerpt(ev.anchor, 40)} (line {ev.start_mark.line + 1})"
                    )
                add = sizes.get(ev.anchor, 1)
            else:
                continue
            if stack:
                stack[-1][1] += add
                if stack[-1][1] > limits.max_nodes:
                    raise ConfigError(
                        name, "", f"more than {limits.max_nodes} values with aliases expanded (an anchor bomb?)"
                    )
            else:
                total += add
    except yaml.YAMLError:
        return  # malformed: load_yaml reports it with its position


class ConfigError(ValueError):
    """A configuration file is invalid; ``str(err)`` is ``file: key.path: reason``."""

    def __init__(self, file: str, path: str, reason: str) -> None:
        self.file = file
        self.path = path
        self.reason = reason
        where = f"{file}: {path}" if path else file
        super().__init__(f"{where}: {reason}")


def read_bounded(file: str | Path, max_bytes: int = LIMITS.max_bytes) -> str:
    """The text of a regular file of at most `max_bytes` (a device or a FIFO is refused, never read)."""
    name = str(file)
    try:
        fd = os.open(file, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # a FIFO must not block the open
    except OSError as exc:
        raise ConfigError(name, "", f"cannot read file ({exc.strerror or exc})") from exc
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(name, "", "not a regular file")
        if st.st_size > max_bytes:
            raise ConfigError(name, "", f"file of {st.st_size} bytes exceeds the limit of {max_bytes} bytes")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ConfigError(name, "", f"cannot read file ({exc.strerror or exc})") from exc
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise ConfigError(name, "", f"file exceeds the limit of {max_bytes} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(name, "", f"not UTF-8 text (byte {exc.start})") from None


def load_yaml(file: str | Path, limits: Limits = LIMITS) -> Reader:
    """Parse a YAML file whose top level is a mapping; return a Reader on it (bounded: see `Limits`)."""
    name = str(file)
    text = read_bounded(file, limits.max_bytes)
    _check_shape(name, text, limits)
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(name, "", f"malformed YAML{at}: {_excerpt(problem, 200)[1:-1]}") from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. an integer of more than 4300 digits
        raise ConfigError(name, "", f"unreadable value: {type(exc).__name__}: {str(exc)[:120]}") from None
    if not isinstance(data, Mapping):
        raise ConfigError(name, "", f"expected a mapping at the top level, got {_kind(data)}")
    return Reader(data, name, "")


def _kind(v: Any) -> str:
    if v is None:
        return "nothing (null)"
    return f"{type(v).__name__} {_excerpt(v)}" if not isinstance(v, (dict, list)) else type(v).__name__


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v: Any) -> bool:
    """A number that is a finite float (an integer too large for a float is not)."""
    try:
        return _is_number(v) and math.isfinite(float(v))
    except OverflowError:
        return False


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
            raise self.error(
                _excerpt(extra[0], 60)[1:-1] if len(extra[0]) > 57 else extra[0],
                f"unknown key (allowed: {', '.join(sorted(self._used))})",
            )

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
        if not _finite(v):
            raise self.error(key, f"expected a finite number{u}, got {_excerpt(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"expected a finite number{u}, got {v}")
        if min is not None and v < min:
            raise self.error(key, f"must be >= {min}{u}, got {v}")
        if max is not None and v > max:
            raise self.error(key, f"must be <= {max}{u}, got {v}")
        return v

    def int(self, key: str, default: Any = _MISSING, *, min: int | None = None, max: int = 2**53) -> int:
        v = self._get(key, default)
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.error(key, f"expected an integer, got {_kind(v)}")
        if min is not None and v < min:
            raise self.error(key, f"must be >= {min}, got {_excerpt(v)}")
        if v > max:
            raise self.error(key, f"must be <= {max}, got {_excerpt(v)}")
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
            raise self.error(key, f"expected one of {', '.join(choices)}, got {_excerpt(v)}")
        return v

    def vector(
        self, key: str, n: int, default: Any = _MISSING, *, unit: str = "", max_abs: float = 1e7
    ) -> tuple[float, ...]:
        """n finite numbers, each of magnitude <= max_abs (no physical vector of the team is 1e30)."""
        v = self._get(key, default)
        u = f" ({unit})" if unit else ""
        ok = isinstance(v, (list, tuple)) and len(v) == n and all(_finite(x) for x in v)
        if not ok:
            raise self.error(key, f"expected a list of {n} finite numbers{u}, got {_excerpt(v)}")
        if any(abs(float(x)) > max_abs for x in v):
            raise self.error(key, f"components must be within +-{max_abs:g}{u}, got {_excerpt(v)}")
        return tuple(float(x) for x in v)

    def position(self, key: str, default: Any = _MISSING, *, dim: int = 3) -> tuple[float, ...]:
        """An ENU position (m) within the team's world: |x|, |y| <= 100 km, z in [-1 km, 20 km]."""
        p = self.vector(key, dim, default, unit="m ENU")
        if any(abs(x) > 100_000.0 for x in p[:2]):
            raise self.error(key, f"horizontal position beyond 100 km of the origin: {_excerpt(list(p))}")
        if dim == 3 and not -1_000.0 <= p[2] <= 20_000.0:
            raise self.error(key, f"altitude {p[2]:g} m is outside [-1000, 20000] m")
        return p

    def str_list(self, key: str, default: Any = _MISSING) -> list[str]:
        v = self._get(key, default)
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise self.error(key, f"expected a list of non-empty strings, got {_excerpt(v)}")
        return list(v)

    def points(
        self,
        key: str,
        dim: int = 2,
        default: Any = _MISSING,
        *,
        min_len: int = 1,
        unit: str = "",
        max_abs: float = 1e6,
        max_len: int = 10_000,
    ) -> list:
        """A list of points, each a list of `dim` finite numbers within +-max_abs (e.g. a polygon's vertices)."""
        v = self._get(key, default)
        u = f" ({unit})" if unit else ""
        if not isinstance(v, list) or len(v) < min_len:
            raise self.error(key, f"expected a list of at least {min_len} points{u}, got {_kind(v)}")
        if len(v) > max_len:
            raise self.error(key, f"{len(v)} points exceed the limit of {max_len}")
        out = []
        for i, p in enumerate(v):
            ok = isinstance(p, (list, tuple)) and len(p) == dim and all(_finite(x) for x in p)
            if not ok:
                raise self.error(f"{key}[{i}]", f"expected a list of {dim} finite numbers{u}, got {_excerpt(p)}")
            if any(abs(float(x)) > max_abs for x in p):
                raise self.error(f"{key}[{i}]", f"components must be within +-{max_abs:g}{u}, got {_excerpt(p)}")
            out.append(tuple(float(x) for x in p))
        return out

    def entries(self, key: str, default: Any = _MISSING, *, max_len: int = 10_000) -> list:
        """A list whose items are non-empty strings or mappings (returned as Readers)."""
        v = self._get(key, default)
        if not isinstance(v, list):
            raise self.error(key, f"expected a list, got {_kind(v)}")
        if len(v) > max_len:
            raise self.error(key, f"{len(v)} entries exceed the limit of {max_len}")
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

    def sections(self, key: str, default: Any = _MISSING, *, min_len: int = 0, max_len: int = 10_000) -> list[Reader]:
        v = self._get(key, default)
        if not isinstance(v, list):
            raise self.error(key, f"expected a list, got {_kind(v)}")
        if len(v) < min_len:
            raise self.error(key, f"expected at least {min_len} entries, got {len(v)}")
        if len(v) > max_len:
            raise self.error(key, f"{len(v)} entries exceed the limit of {max_len}")
        out = []
        for i, item in enumerate(v):
            p = f"{self._key_path(key)}[{i}]"
            if not isinstance(item, Mapping):
                raise ConfigError(self.file, p, f"expected a mapping, got {_kind(item)}")
            out.append(Reader(item, self.file, p))
        return out
