"""Hosting agents in one process: callback containment, trimmed entities, shared team subscriptions.

The pure part (no rclpy import): `CallbackLedger` counts callback failures per (agent, callback),
decides what is logged (the first failure of each pair, with a short repr of the input) and
summarises each agent as a diagnostic status; `Guarded` wraps one callback so that an exception
in it is recorded and never reaches the executor. The ROS part (`Hosting`, rclpy imported when it
is built) applies this to rclpy nodes, duck typed on rclpy 7 (Jazzy):

- every subscription, timer and service callback of every node is wrapped (again at every
  diagnostics period, for entities created later); a service whose callback failed answers
  with a default response;
- the default QoS-event handlers rclpy adds to every publisher and subscription (two waitables
  each: incompatible QoS / type warnings) are removed; handlers a node asked for stay;
- subscriptions of several nodes of the process to the same team-wide topic (``/sim/...``,
  ``/team/...``) with the same type and QoS become one, whose callback fans each message out to
  every agent's own (guarded) callback, in creation order;
- one publisher of diagnostic_msgs/DiagnosticArray on /diagnostics per process, with one status
  per agent (OK, or WARN with the failure counts and the last error), every `period` s of wall
  time.

The executor is rclpy's EventsExecutor or its SingleThreadedExecutor (`make_executor`); see
docs/runtime.md for what each costs.
"""

from __future__ import annotations

import inspect
import os
import re
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

#: topics a process subscribes to once for all its agents
TEAM_PREFIXES = ("/sim/", "/team/")
#: executor names understood by make_executor (the UAV_EXECUTOR environment variable)
EXECUTORS = ("events", "single")


_MSG_MODULE = re.compile(r"\b[A-Za-z_][A-Za-z0-9_]*\.(?:msg|srv|action)\.")


def short_repr(obj: object, limit: int = 300) -> str:
    """repr of a callback's input, at most `limit` characters (ROS messages print every field; their
    package prefixes, ``uav_team_msgs.msg.``, are left out)."""
    try:
        text = repr(obj)
    except Exception as exc:  # noqa: BLE001 - a broken __repr__ must not hide the original error
        text = f"<{type(obj).__name__}: repr failed: {type(exc).__name__}>"
    text = _MSG_MODULE.sub("", text.replace("\n", " "))
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass
class CallbackRecord:
    count: int = 0
    first_wall: float = 0.0
    last_wall: float = 0.0
    last_error: str = ""
    last_input: str = ""
    seq: int = 0  # order of the last failure among all of the ledger's


@dataclass
class AgentStatus:
    """One agent's summary: level 0 OK, 1 WARN (diagnostic_msgs/DiagnosticStatus levels)."""

    name: str
    level: int
    message: str
    values: list[tuple[str, str]] = field(default_factory=list)


class CallbackLedger:
    """Failures of callbacks per (agent, callback), for one process.

    ``record`` returns the log line for the first failure of a pair and None for the next ones
    (they are counted only: a callback failing at 50 Hz must not flood the log).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.records: dict[tuple[str, str], CallbackRecord] = {}
        self.agents: list[str] = []
        self.seq = 0

    def add_agent(self, agent: str) -> None:
        if agent not in self.agents:
            self.agents.append(agent)

    def record(self, agent: str, callback: str, exc: BaseException, inputs: tuple) -> str | None:
        self.add_agent(agent)
        now = self.clock()
        r = self.records.setdefault((agent, callback), CallbackRecord(first_wall=now))
        r.count += 1
        r.last_wall = now
        self.seq += 1
        r.seq = self.seq
        r.last_error = f"{type(exc).__name__}: {short_repr(str(exc), 160)}"
        r.last_input = ", ".join(short_repr(a) for a in inputs) if inputs else "(none)"
        if r.count > 1:
            return None
        where = traceback.extract_tb(exc.__traceback__)
        at = f" at {where[-1].filename.rsplit('/', 1)[-1]}:{where[-1].lineno}" if where else ""
        return (
            f"callback {callback} failed ({r.last_error}{at}) on input {r.last_input}; "
            "the agent goes on (further failures of this callback are counted on /diagnostics)"
        )

    def total(self, agent: str | None = None) -> int:
        return sum(r.count for (a, _), r in self.records.items() if agent is None or a == agent)

    def statuses(self) -> list[AgentStatus]:
        out = []
        for agent in self.agents:
            recs = [(cb, r) for (a, cb), r in self.records.items() if a == agent]
            if not recs:
                out.append(AgentStatus(agent, 0, "ok", [("callback errors", "0")]))
                continue
            cb, last = max(recs, key=lambda x: x[1].seq)
            total = sum(r.count for _, r in recs)
            values = [("callback errors", str(total))]
            values += [(f"errors in {c}", str(r.count)) for c, r in recs]
            values += [("last error", f"{cb}: {last.last_error}"), ("last input", last.last_input)]
            out.append(AgentStatus(agent, 1, f"{total} callback error(s); last in {cb}: {last.last_error}", values))
        return out


class Guarded:
    """A callback whose exceptions are recorded in a ledger instead of raised.

    `fallback(args)` gives the value returned after a failure (a service's response object);
    exceptions of the types in `passthrough` (shutdown), any exception while `stopping()` is true
    (a publish on a context already shut down) and BaseExceptions that are not Exceptions are
    raised as before.
    """

    __slots__ = ("fn", "agent", "name", "ledger", "log", "fallback", "passthrough", "stopping", "__signature__")

    def __init__(
        self,
        fn: Callable,
        agent: str,
        name: str,
        ledger: CallbackLedger,
        log: Callable[[str], None],
        fallback: Callable[[tuple], object] | None = None,
        passthrough: tuple[type[BaseException], ...] = (),
        stopping: Callable[[], bool] | None = None,
    ) -> None:
        self.fn, self.agent, self.name, self.ledger, self.log = fn, agent, name, ledger, log
        self.fallback = fallback
        self.passthrough = passthrough
        self.stopping = stopping
        self.__signature__ = signature_of(fn)  # rclpy passes MessageInfo to a callback whose signature takes it

    def _failed(self, exc: Exception, args: tuple):
        if self.stopping is not None and self.stopping():
            raise exc
        line = self.ledger.record(self.agent, self.name, exc, args)
        if line is not None:
            self.log(line)
        return self.fallback(args) if self.fallback else None

    def __call__(self, *args):
        try:
            out = self.fn(*args)
        except self.passthrough:
            raise
        except Exception as exc:  # noqa: BLE001 - containment is the point
            return self._failed(exc, args)
        if inspect.isawaitable(out):
            return self._await(out, args)
        return out

    async def _await(self, aw, args: tuple):
        try:
            return await aw
        except self.passthrough:
            raise
        except Exception as exc:  # noqa: BLE001
            return self._failed(exc, args)


def signature_of(fn: Callable) -> inspect.Signature | None:
    """`fn`'s signature for a wrapper to carry as ``__signature__`` (None if it has none).

    rclpy decides from a subscription callback's signature whether to pass the MessageInfo (source
    timestamp, publication sequence number) as a second argument: one that binds one argument gets the
    message only. A wrapper taking ``*args`` would hide a wrapped ``(msg, info)`` callback's wish."""
    try:
        return inspect.signature(fn)
    except (TypeError, ValueError):
        return None


def takes_message_info(fn: Callable) -> bool:
    """rclpy's rule (Subscription.callback): True if `fn` cannot take one argument but can take two."""
    sig = signature_of(fn)
    if sig is None:
        return False
    try:
        sig.bind(object())
        return False
    except TypeError:
        pass
    try:
        sig.bind(object(), object())
        return True
    except TypeError:
        return False


class FanOut:
    """One subscription's callback delivering each message to several agents' callbacks (message only:
    `Hosting.share_team_topics` leaves a subscription that takes the MessageInfo unshared)."""

    __slots__ = ("targets",)

    def __init__(self, targets: Iterable[Callable]) -> None:
        self.targets = list(targets)

    def __call__(self, msg) -> None:
        for t in self.targets:
            t(msg)


def callback_name(fn: Callable) -> str:
    """A readable name of a callback: its function name (``_on_detections``), or its type's; through
    wrappers that keep the wrapped callable as ``fn``, ``deliver`` (validate's guards) or ``__wrapped__``."""
    for _ in range(8):
        inner = next((getattr(fn, a) for a in ("fn", "deliver", "__wrapped__") if callable(getattr(fn, a, None))), None)
        if inner is None:
            break
        fn = inner
    return getattr(fn, "__name__", None) or type(fn).__name__


def share_groups(subs: Iterable[tuple[str, object, object, object]], prefixes=TEAM_PREFIXES) -> list[list]:
    """Group subscriptions (topic, type, qos, handle) that can share one reader: the same
    team-wide topic, type and QoS; groups of two or more, each in the given order."""
    groups: dict[tuple, list] = {}
    for topic, typ, qos, handle in subs:
        if not topic.startswith(prefixes):
            continue
        groups.setdefault((topic, typ, qos), []).append(handle)
    return [g for g in groups.values() if len(g) > 1]


# --- the ROS shell -------------------------------------------------------------------------------------
def make_executor(kind: str, context=None):
    """An rclpy executor by name: 'events' (rclpy.experimental.EventsExecutor) or 'single'."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    raise ValueError(f"unknown executor {kind!r}; one of {', '.join(EXECUTORS)}")


def _qos_key(qos) -> tuple:
    """A hashable form of an rclpy QoSProfile (every policy, as text)."""
    return tuple(str(getattr(qos, k, None)) for k in getattr(qos, "__slots__", ()))


class Hosting:
    """Containment, trimming, sharing and /diagnostics for the nodes of one process (see the module doc)."""

    def __init__(self, nodes: list, period: float = 1.0, share: bool | None = None, trim: bool | None = None) -> None:
        from rclpy.executors import ExternalShutdownException

        # UAV_HOSTING_TRIM=0: keep rclpy's entities as they are (the A/B switch of docs/runtime.md)
        plain = os.environ.get("UAV_HOSTING_TRIM", "1").strip() == "0"
        share = not plain if share is None else share
        trim = not plain if trim is None else trim

        self.nodes = list(nodes)
        self.ledger = CallbackLedger()
        self.passthrough = (ExternalShutdownException, KeyboardInterrupt)
        self.trim = trim
        self.removed_handlers = 0
        self.shared = 0
        for n in self.nodes:
            self.ledger.add_agent(n.get_fully_qualified_name())
        self.guard_all()
        if share:
            self.share_team_topics()
        self.pub = None
        if self.nodes and period > 0:
            self._start_diagnostics(period)

    # -- containment --
    def guard_node(self, node) -> None:
        agent = node.get_fully_qualified_name()
        logger = node.get_logger()

        def log(line: str) -> None:
            logger.error(line)

        ctx = node.context
        kw = {"passthrough": self.passthrough, "stopping": lambda: not ctx.ok()}
        for sub in list(node.subscriptions):
            if not isinstance(sub.callback, (Guarded, FanOut)):
                sub.callback = Guarded(sub.callback, agent, callback_name(sub.callback), self.ledger, log, **kw)
        for tmr in list(node.timers):
            if not isinstance(tmr.callback, Guarded):
                tmr.callback = Guarded(tmr.callback, agent, callback_name(tmr.callback), self.ledger, log, **kw)
        for srv in list(node.services):
            if not isinstance(srv.callback, Guarded):
                srv.callback = Guarded(srv.callback, agent, callback_name(srv.callback), self.ledger, log,
                                       fallback=lambda args: args[1] if len(args) > 1 else None, **kw)  # fmt: skip
        if self.trim:
            self.trim_node(node)

    def guard_all(self) -> None:
        for n in self.nodes:
            self.guard_node(n)

    # -- fewer wait-set entities --
    def trim_node(self, node) -> None:
        """Remove rclpy's default QoS-event handlers (they only log QoS / type mismatches)."""
        for ent in (*node.publishers, *node.subscriptions):
            handlers = list(getattr(ent, "event_handlers", []) or [])
            keep = []
            for h in handlers:
                if getattr(getattr(h, "callback", None), "__name__", "").startswith("_default_"):
                    try:
                        node.remove_waitable(h)
                    except ValueError:
                        pass
                    h.destroy()
                    self.removed_handlers += 1
                else:
                    keep.append(h)
            if len(keep) != len(handlers):
                ent.event_handlers = keep

    def share_team_topics(self) -> None:
        subs = [
            (s.topic_name, s.msg_type, _qos_key(s.qos_profile), (n, s))
            for n in self.nodes
            for s in n.subscriptions
            if not isinstance(s.callback, FanOut) and not takes_message_info(s.callback)
        ]
        for group in share_groups(subs):
            (_, keeper), rest = group[0], group[1:]
            keeper.callback = FanOut([keeper.callback, *(s.callback for _, s in rest)])
            for n, s in rest:
                n.destroy_subscription(s)
                self.shared += 1

    # -- /diagnostics --
    def _start_diagnostics(self, period: float) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self._DiagnosticArray = DiagnosticArray
        qos = QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
            history=HistoryPolicy.KEEP_LAST,
            depth=10,
        )
        host = self.nodes[0]
        self.pub = host.create_publisher(DiagnosticArray, "/diagnostics", qos)
        self.timer = host.create_timer(period, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        ctx = host.context
        self.timer.callback = Guarded(self.timer.callback, host.get_fully_qualified_name(), "diagnostics",
                                      self.ledger, host.get_logger().error, passthrough=self.passthrough,
                                      stopping=lambda: not ctx.ok())  # fmt: skip
        if self.trim:
            self.trim_node(host)

    def diagnostic_array(self):
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        msg = self._DiagnosticArray()
        msg.header.stamp = self.nodes[0].get_clock().now().to_msg()
        for st in self.ledger.statuses():
            ns = st.name.rsplit("/", 1)[0].strip("/")
            msg.status.append(
                DiagnosticStatus(
                    level=bytes([st.level]),
                    name=st.name,
                    message=st.message,
                    hardware_id=ns or "team",
                    values=[KeyValue(key=k, value=v) for k, v in st.values],
                )
            )
        return msg

    def tick(self) -> None:
        self.guard_all()  # entities created since the last period
        self.pub.publish(self.diagnostic_array())

    def entity_counts(self) -> dict[str, int]:
        """What the wait set holds for these nodes (the cost the executor pays per round)."""
        c = {"nodes": len(self.nodes), "subscriptions": 0, "timers": 0, "services": 0, "clients": 0, "waitables": 0}
        for n in self.nodes:
            c["subscriptions"] += len(list(n.subscriptions))
            c["timers"] += len(list(n.timers))
            c["services"] += len(list(n.services))
            c["clients"] += len(list(n.clients))
            c["waitables"] += len(list(n.waitables))
        return c
