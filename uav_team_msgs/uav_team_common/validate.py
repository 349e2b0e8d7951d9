"""Checks of every input that crosses a boundary: finite AND within physical ranges.

Pure Python + numpy (no rclpy). Every check raises `Rejected` whose message names
the input (``what``) and the reason, with the offending value quoted short::

    /sim/set_wind wind: |v| = 1e+09 m/s exceeds 60 m/s

`Rejections` counts them per input and reason and formats one log line each,
so a subscriber or a service can say what it dropped and how often. The ranges
below are the team's physical envelope (small UAVs over a few km of terrain,
with a wide margin); a value outside them is not a vehicle's, it is an error.
"""

from __future__ import annotations

import inspect
import math
from collections import Counter
from collections.abc import Callable, Iterable, Sequence, Sized
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

# -- the physical envelope (SI, ENU about the scenario origin) ----------------------
MAX_HORIZONTAL_M = 100_000.0  #: |x|, |y| of any position: 100 km about the origin
MIN_ALTITUDE_M = -1_000.0  #: z: below the Dead Sea shore, with margin
MAX_ALTITUDE_M = 20_000.0  #: z: above any small UAV's ceiling
MAX_SPEED_MS = 200.0  #: |v| of any vehicle, target or obstacle, m/s
MAX_WIND_MS = 35.0  #: steady wind, m/s (hurricane force is 33; measured: 59 m/s broke the F450 model)
MAX_TURBULENCE_MS = 15.0  #: Dryden sigma_w, m/s ("severe" is ~7 m/s)
MAX_ANGLE_RAD = 100.0  #: an angle (yaw, bearing) in any winding, rad
MAX_RATE_RADS = 20.0  #: an angular rate, rad/s
MAX_VARIANCE_M2 = 1.0e8  #: a diagonal covariance entry (10 km 1-sigma)
MAX_RANGE_M = 100_000.0  #: a sensor range or a radius, m
MAX_DURATION_S = 1.0e6  #: a fault or timeout duration, s
MAX_STAMP_S = float(2**31 - 1)  #: a ROS time, s (int32 seconds)
MAX_ID_LEN = 64  #: a vehicle / track / task id
MAX_ARRAY_LEN = 1_000  #: entries of one array message (detections, neighbours, ...)
EXCERPT_LEN = 80  #: characters of a bad value quoted in an error


class Rejected(ValueError):
    """An input failed a check; ``what`` names it, ``reason`` says why."""

    def __init__(self, what: str, reason: str) -> None:
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


def excerpt(value: object, limit: int = EXCERPT_LEN) -> str:
    """repr(value), at most `limit` characters (a hostile value is never quoted whole)."""
    try:
        if isinstance(value, (str, bytes)) and len(value) > 4 * limit:
            value = value[: 4 * limit]  # repr of a 2 GB string would be 2 GB
        if isinstance(value, (list, tuple)) and len(value) > limit:
            value = type(value)(value[:limit])
        text = repr(value)
    except Exception as exc:  # a hostile __repr__
        text = f"<unprintable {type(value).__name__}: {type(exc).__name__}>"
    text = "".join(c if c.isprintable() else "?" for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def short(text: str, limit: int = 300) -> str:
    """`text` made printable and cut to `limit` characters (for messages built from hostile input)."""
    text = "".join(c if c.isprintable() else "?" for c in str(text)[: 4 * limit])
    return text if len(text) <= limit else text[: limit - 3] + "..."


# -- scalars and vectors -------------------------------------------------------------
def number(what: str, x: object, lo: float = -math.inf, hi: float = math.inf, unit: str = "") -> float:
    """A finite real in [lo, hi]; returns it as float."""
    u = f" {unit}" if unit else ""
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise Rejected(what, f"expected a number{u}, got {excerpt(x)}")
    try:
        v = float(x)
    except OverflowError:
        raise Rejected(what, f"integer too large: {excerpt(x)}") from None
    if not math.isfinite(v):
        raise Rejected(what, f"not finite ({v})")
    if v < lo or v > hi:
        raise Rejected(what, f"{v:g}{u} is outside [{lo:g}, {hi:g}]{u}")
    return v


def optional_number(what: str, x: float, lo: float, hi: float, unit: str = "") -> float:
    """NaN (= not given, the messages' convention) or a number in [lo, hi]; inf is refused."""
    if isinstance(x, float) and math.isnan(x):
        return x
    return number(what, x, lo, hi, unit)


def vector(what: str, v: Sequence[float], n: int = 3, max_norm: float = math.inf, unit: str = "") -> tuple:
    """n finite numbers with Euclidean norm <= max_norm."""
    u = f" {unit}" if unit else ""
    if len(v) != n:
        raise Rejected(what, f"expected {n} numbers, got {len(v)}")
    out = tuple(number(f"{what}[{i}]", x) for i, x in enumerate(v))
    norm = math.sqrt(sum(x * x for x in out))
    if norm > max_norm:
        raise Rejected(what, f"|v| = {norm:g}{u} exceeds {max_norm:g}{u}")
    return out


def position(what: str, p: Sequence[float], *, optional: bool = False) -> tuple[float, float, float]:
    """An ENU position within the team's world (MAX_HORIZONTAL_M, [MIN, MAX]_ALTITUDE_M).

    With ``optional``, an all-NaN position (= not given) passes as it is.
    """
    if optional and len(p) == 3 and all(isinstance(x, float) and math.isnan(x) for x in p):
        return (math.nan, math.nan, math.nan)
    x = number(f"{what}.x", p[0], -MAX_HORIZONTAL_M, MAX_HORIZONTAL_M, "m")
    y = number(f"{what}.y", p[1], -MAX_HORIZONTAL_M, MAX_HORIZONTAL_M, "m")
    z = number(f"{what}.z", p[2], MIN_ALTITUDE_M, MAX_ALTITUDE_M, "m")
    return (x, y, z)


def velocity(what: str, v: Sequence[float], max_speed: float = MAX_SPEED_MS) -> tuple[float, float, float]:
    return vector(what, v, 3, max_speed, "m/s")


def angle(what: str, a: float, *, optional: bool = False) -> float:
    if optional:
        return optional_number(what, a, -MAX_ANGLE_RAD, MAX_ANGLE_RAD, "rad")
    return number(what, a, -MAX_ANGLE_RAD, MAX_ANGLE_RAD, "rad")


def covariance(what: str, flat: Iterable[float], n: int, max_variance: float = MAX_VARIANCE_M2) -> np.ndarray:
    """An n x n covariance (row-major flat): finite, symmetric, positive semi-definite, bounded.

    All zeros is accepted (the messages' "unknown"); the caller applies its own floor.
    """
    a = np.asarray(list(flat), dtype=float)
    if a.size != n * n:
        raise Rejected(what, f"expected {n * n} entries, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise Rejected(what, "not finite")
    c = a.reshape(n, n)
    big = float(np.max(np.abs(c)))
    if big > max_variance:
        raise Rejected(what, f"entry {big:g} exceeds {max_variance:g}")
    if not np.allclose(c, c.T, rtol=1e-6, atol=1e-9 * max(1.0, big)):
        raise Rejected(what, "not symmetric")
    if big > 0.0:
        lo = float(np.min(np.linalg.eigvalsh(0.5 * (c + c.T))))
        if lo < -1e-9 * big:
            raise Rejected(what, f"not positive semi-definite (eigenvalue {lo:g})")
    return c


def stamp(
    what: str, sec: int, nanosec: int, now: float | None = None, past: float = math.inf, future: float = 5.0
) -> float:
    """A builtin_interfaces/Time as seconds: >= 0, < MAX_STAMP_S, and (with `now`) within [now - past, now + future]."""
    if not (0 <= int(nanosec) < 1_000_000_000):
        raise Rejected(what, f"nanosec {nanosec} is outside [0, 1e9)")
    if sec < 0:
        raise Rejected(what, f"negative time ({sec} s)")
    t = sec + nanosec * 1e-9
    if t > MAX_STAMP_S:
        raise Rejected(what, f"time {t:g} s is beyond {MAX_STAMP_S:g} s")
    if now is not None and math.isfinite(now):
        if t > now + future:
            raise Rejected(what, f"stamp {t:.3f} s is {t - now:.3g} s in the future (limit {future:g} s)")
        if t < now - past:
            raise Rejected(what, f"stamp {t:.3f} s is {now - t:.3g} s old (limit {past:g} s)")
    return t


def identifier(what: str, s: object, *, allow_empty: bool = False) -> str:
    """An id: 1..MAX_ID_LEN characters of [A-Za-z0-9_-], starting with a letter (ROS name rules)."""
    if not isinstance(s, str):
        raise Rejected(what, f"expected a string, got {excerpt(s)}")
    if not s:
        if allow_empty:
            return s
        raise Rejected(what, "empty")
    if len(s) > MAX_ID_LEN:
        raise Rejected(what, f"longer than {MAX_ID_LEN} characters: {excerpt(s)}")
    if not (s[0].isascii() and s[0].isalpha()) or not all(c.isascii() and (c.isalnum() or c in "_-") for c in s):
        raise Rejected(what, f"not an id (a letter, then letters, digits, '_' or '-'): {excerpt(s)}")
    return s


def frame(what: str, frame_id: str, expected: Sequence[str]) -> str:
    """A header.frame_id among `expected` ('' counts as the first: not every publisher fills it)."""
    if frame_id == "" or frame_id in expected:
        return frame_id
    raise Rejected(what, f"frame_id {excerpt(frame_id)} is not {' or '.join(map(repr, expected))}")


def length(what: str, seq: Sized, hi: int = MAX_ARRAY_LEN) -> int:
    n = len(seq)
    if n > hi:
        raise Rejected(what, f"{n} entries exceed {hi}")
    return n


# -- message-shaped checks (duck typed: geometry_msgs Point/Vector3 have .x .y .z) ---
def xyz(p) -> tuple[float, float, float]:
    return (p.x, p.y, p.z)


def clock_message(what: str, sec: int, nanosec: int, last: float | None, max_jump: float) -> float:
    """A /clock time: >= 0 and no forward jump of more than `max_jump` s from the last accepted one."""
    t = stamp(what, sec, nanosec)
    if last is not None and t - last > max_jump:
        raise Rejected(what, f"jumps {t - last:.3g} s forward (limit {max_jump:g} s)")
    return t


# -- counting --------------------------------------------------------------------------
@dataclass
class Rejections:
    """Counts rejected inputs per (input, reason class) and logs each kind once per `every`.

    ``log`` receives one line naming the input, the reason and the running count.
    """

    log: Callable[[str], None] | None = None
    every: int = 100  # log the 1st, then every 100th of the same kind

    def __post_init__(self) -> None:
        self.counts: Counter[tuple[str, str]] = Counter()

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def note(self, err: Rejected, context: str = "") -> str:
        key = (err.what.split("[")[0].split(".")[0], err.reason.split(" ")[0])
        self.counts[key] += 1
        n = self.counts[key]
        line = f"rejected {context + ' ' if context else ''}{err.what}: {err.reason} ({n} of this kind so far)"
        if self.log is not None and (n == 1 or n % self.every == 0):
            self.log(line)
        return line

    def summary(self) -> str:
        return ", ".join(f"{w} ({r}...): {n}" for (w, r), n in sorted(self.counts.items())) or "none"


# -- /clock ---------------------------------------------------------------------------
#: Largest forward step of /clock accepted in one message (a simulator restart may go back to 0).
MAX_CLOCK_JUMP_S = 86_400.0


class ClockGuard:
    """Checks /clock messages before rclpy's TimeSource takes them (rclpy raises on a negative
    time, inside the executor: one bad /clock message killed every node of a process).

    ``install(time_source, log)`` wraps the TimeSource's /clock subscription callback; a
    refused message is counted, logged (first, then every 100th) and goes no further.
    Duck typed on rclpy's TimeSource (``_clock_sub``, ``clock_callback``): no rclpy import.
    """

    def __init__(self, deliver: Callable[[object], None], log: Callable[[str], None] | None = None) -> None:
        self.deliver = deliver
        self.last: float | None = None
        self.rejections = Rejections(log)

    def __call__(self, msg) -> None:
        try:
            t = clock_message("/clock", msg.clock.sec, msg.clock.nanosec, self.last, MAX_CLOCK_JUMP_S)
        except Rejected as err:
            self.rejections.note(err)
            return
        self.last = t
        self.deliver(msg)

    @classmethod
    def install(cls, time_source, log: Callable[[str], None] | None = None) -> ClockGuard | None:
        sub = getattr(time_source, "_clock_sub", None)
        if sub is None or isinstance(sub.callback, ClockGuard):
            return None
        guard = cls(sub.callback, log)
        sub.callback = guard
        return guard


def guard_clock(node) -> ClockGuard | None:
    """Install a ClockGuard on an rclpy node's /clock subscription (if it uses sim time)."""
    log = node.get_logger().warning
    return ClockGuard.install(getattr(node, "_time_source", None), lambda line: log(line))


# -- any ROS message: a generic walk at every subscription of an agent ----------------
#: Field-name parts whose value may be +-inf ("none", "never", "unbounded" in the contract's messages).
INF_OK = ("time", "distance", "range", "duration", "limit", "horizon", "age", "latency", "cost", "separation",
          "threshold", "endurance")  # fmt: skip
#: Field-name parts that hold seconds (wall-clock values are ~1.8e9).
SECONDS = ("time", "age", "duration", "limit", "onset", "deadline", "period", "stamp")
MAX_FIELD = 1.0e7  #: any other float field: no SI quantity of the team is larger
MAX_SEQUENCE = 10_000  #: entries of one sequence field
MAX_STRING = 100_000  #: characters of one string field


@lru_cache(maxsize=4096)
def _bounds(field: str) -> tuple[float, float, bool]:
    """(lo, hi, inf allowed) of a float field, from its name."""
    f = field.lower()
    if f == "latitude":
        return -90.0, 90.0, False
    if f == "longitude":
        return -180.0, 180.0, False
    hi = MAX_STAMP_S if any(s in f for s in SECONDS) else (1e12 if ("cost" in f or "residual" in f) else MAX_FIELD)
    return -hi, hi, any(s in f for s in INF_OK)


_PLANS: dict[type, list[tuple[str, str]]] = {}


def _plan(cls: type) -> list[tuple[str, str]]:
    plan = _PLANS.get(cls)
    if plan is None:
        plan = []
        for name, t in cls.get_fields_and_field_types().items():
            base = t.split("<", 1)[-1].rstrip(">").split("[")[0].split(",")[0]
            seq = t.startswith("sequence") or "[" in t
            if t == "builtin_interfaces/Time":
                kind = "stamp"
            elif base in ("double", "float"):
                kind = "floats" if seq else "float"
            elif base in ("string", "wstring"):
                kind = "strings" if seq else "string"
            elif "/" in base:
                kind = "msgs" if seq else "msg"
            elif seq:
                kind = "seq"
            else:
                continue  # ints, bools, bytes: their type bounds them
            plan.append((name, kind))
        _PLANS[cls] = plan
    return plan


def check_message(msg, what: str = "", depth: int = 0) -> None:
    """Walk a ROS message: every float finite (NaN passes: "not given" in the contract; inf only where
    the field name allows it) and within its physical bound, covariances symmetric PSD and bounded,
    stamps >= 0, sequences and strings bounded. Raises Rejected naming the field path."""
    if depth > 16:
        raise Rejected(what, "nested too deep")
    for name, kind in _plan(type(msg)):
        v = getattr(msg, name)
        path = f"{what}.{name}" if what else name
        if kind == "float":
            if v != v:  # NaN
                continue
            lo, hi, inf_ok = _bounds(name)
            if math.isinf(v):
                if not (inf_ok and v > 0):  # "none" / "never" is +inf; -inf is never meant
                    raise Rejected(path, f"not finite ({v})")
            elif v < lo or v > hi:
                raise Rejected(path, f"{v:g} is outside [{lo:g}, {hi:g}]")
        elif kind == "floats":
            n = len(v)
            if n > MAX_SEQUENCE:
                raise Rejected(path, f"{n} entries exceed {MAX_SEQUENCE}")
            if not n:
                continue
            if n <= _SMALL and _small_floats_ok(name, v.tolist() if hasattr(v, "tolist") else list(v)):
                continue  # the usual case of a covariance or a short vector, in plain Python
            a = np.asarray(v, dtype=float)
            lo, hi, inf_ok = _bounds(name)
            if np.isfinite(a).all():  # the usual case: one pass
                mx, mn = float(a.max()), float(a.min())
                fin = a
            else:
                if np.isneginf(a).any() or (not inf_ok and np.isinf(a).any()):
                    raise Rejected(path, "not finite (inf)")
                fin = a[np.isfinite(a)]
                mx, mn = (float(fin.max()), float(fin.min())) if fin.size else (0.0, 0.0)
            if mn < lo or mx > hi:
                raise Rejected(path, f"an entry is outside [{lo:g}, {hi:g}] ({max(abs(mn), abs(mx)):g})")
            if "covariance" in name and fin.size == n and (mx != 0.0 or mn != 0.0) and a[0] != -1.0:
                k = math.isqrt(n)  # Imu's a[0] = -1 means "unknown"
                if k * k == n and k > 1:
                    _covariance_fast(path, a.reshape(k, k), max(abs(mn), abs(mx)))
        elif kind == "stamp":
            stamp(path, v.sec, v.nanosec)
        elif kind == "string":
            if len(v) > MAX_STRING:
                raise Rejected(path, f"a string of {len(v)} characters (limit {MAX_STRING})")
        elif kind in ("strings", "seq"):
            if len(v) > MAX_SEQUENCE:
                raise Rejected(path, f"{len(v)} entries exceed {MAX_SEQUENCE}")
            if kind == "strings" and any(len(s) > MAX_STRING for s in v):
                raise Rejected(path, f"a string longer than {MAX_STRING} characters")
        elif kind == "msg":
            check_message(v, path, depth + 1)
        elif kind == "msgs":
            if len(v) > MAX_SEQUENCE:
                raise Rejected(path, f"{len(v)} entries exceed {MAX_SEQUENCE}")
            for i, m in enumerate(v):
                check_message(m, f"{path}[{i}]", depth + 1)


_SMALL = 9  #: float arrays up to this length are first checked in plain Python (numpy's per-call cost dominates)


def _small_floats_ok(name: str, xs: list) -> bool:
    """True if a short float array certainly passes check_message's rules: every entry finite and within
    the name's bounds and, for a 3 x 3 covariance, symmetric and positive semi-definite (every principal
    minor >= 0). False means "look closer": the numpy path then decides and names what is wrong."""
    lo, hi, _ = _bounds(name)
    for x in xs:
        if not lo <= x <= hi:  # NaN and inf fail here too
            return False
    if "covariance" not in name or xs[0] == -1.0:  # -1.0 first: "unknown" (Imu), no matrix to check
        return True
    if len(xs) != 9:  # a 2 x 2 one (or no square): the numpy path, unless it is all zeros ("unknown")
        return math.isqrt(len(xs)) ** 2 != len(xs) or len(xs) == 1 or not any(xs)
    a, b, c, d, e, f, g, h, i = xs
    big = max(abs(x) for x in xs)
    if big == 0.0:
        return True
    tol = 1e-6 * big
    if abs(b - d) > tol or abs(c - g) > tol or abs(f - h) > tol:
        return False
    return (
        a >= 0.0 and e >= 0.0 and i >= 0.0
        and a * e - b * d >= 0.0 and a * i - c * g >= 0.0 and e * i - f * h >= 0.0
        and a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) >= 0.0
    )  # fmt: skip


def _covariance_fast(what: str, c: np.ndarray, big: float) -> None:
    if float(np.abs(c - c.T).max()) > 1e-6 * big:
        raise Rejected(what, "not symmetric")
    lo = float(np.linalg.eigvalsh(c)[0])
    if lo < -1e-9 * big:
        raise Rejected(what, f"not positive semi-definite (eigenvalue {lo:g})")


class MessageGuard:
    """A subscription callback behind `check_message`: a refused message is counted, logged
    (first, then every 100th of a kind, naming the topic, the field and the reason) and not delivered."""

    def __init__(self, deliver: Callable, topic: str, rejections: Rejections) -> None:
        self.deliver = deliver
        self.topic = topic
        self.rejections = rejections
        try:  # rclpy passes the MessageInfo only to a callback whose signature takes it: keep the wrapped one's
            self.__signature__ = inspect.signature(deliver)
        except (TypeError, ValueError):
            pass

    def __call__(self, msg, *rest):
        try:
            check_message(msg)
        except Rejected as err:
            self.rejections.note(err, self.topic)
            return None
        return self.deliver(msg, *rest)


class RequestGuard:
    """A service callback behind `check_message`: a refused request is answered (success / accepted
    false, message naming the field and the reason), counted and logged; the callback is not called."""

    def __init__(self, deliver: Callable, service: str, rejections: Rejections) -> None:
        self.deliver = deliver
        self.service = service
        self.rejections = rejections

    def __call__(self, req, res):
        try:
            check_message(req)
        except Rejected as err:
            line = self.rejections.note(err, self.service)
            for flag in ("success", "accepted", "ok"):
                if hasattr(res, flag):
                    setattr(res, flag, False)
            if hasattr(res, "message"):
                res.message = line
            return res
        return self.deliver(req, res)


def guard_node(node) -> Rejections:
    """Put every subscription (but /clock: ClockGuard) and every service (but rclpy's parameter
    services) of an rclpy node behind the generic message checks. Duck typed; returns the counts."""
    log = node.get_logger().warning
    rejections = getattr(node, "input_rejections", None) or Rejections(lambda line: log(line))
    node.input_rejections = rejections
    for sub in list(node.subscriptions):
        topic = sub.topic_name
        if topic == "/clock" or isinstance(sub.callback, (MessageGuard, ClockGuard)):
            continue
        if getattr(sub, "raw", False):
            continue  # serialized bytes, relayed undecoded (foxglove_server): no fields to check
        sub.callback = MessageGuard(sub.callback, topic, rejections)
    for srv in list(node.services):
        name = srv.srv_name
        if name.rsplit("/", 1)[-1] in _PARAM_SERVICES or isinstance(srv.callback, RequestGuard):
            continue
        srv.callback = RequestGuard(srv.callback, name, rejections)
    guard_clock(node)
    return rejections


_PARAM_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
    "get_type_description",
)


def valid_ids(ids: Iterable[str]) -> list[str]:
    """The ids that are valid (`identifier`); an empty or hostile id from a message is left out."""
    out = []
    for s in ids:
        try:
            out.append(identifier("id", s))
        except Rejected:
            continue
    return out
