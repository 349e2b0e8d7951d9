"""Process entry points: one agent per process, or a level's agents for many vehicles.

`run_agent` serves ``ros2 run <pkg> <agent> --ros-args -r __ns:=/uav1 ...``;
`run_stack` serves the ``*_stack`` executables that host a level's agents for a
list of vehicles in one process (``--vehicles uav1,uav2``), with identical node
names and topics. Both exit with status 2 and a one-line reason when a node
refuses its configuration, and shut down cleanly on SIGINT/SIGTERM.

Hosting (uav_team_common.executor, docs/runtime.md): an exception in any callback is
contained (logged once per agent and callback with the input, counted, reported on
/diagnostics; the agent goes on); rclpy's default QoS-event handlers and the
type-description service are not created; team-wide topics are read once per process.
The executor is ``UAV_EXECUTOR`` (``events``: rclpy's EventsExecutor, or ``single``).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from uav_team_common import cli
from uav_team_common.config_reader import ConfigError
from uav_team_common.executor import EXECUTORS, Hosting, make_executor
from uav_team_common.validate import guard_node

NodeFactory = Callable[..., Node]


class AgentConfigError(RuntimeError):
    """A node refuses to start with its parameters; the message says why."""


def vehicle_id_of(node: Node) -> str:
    """The vehicle a per-vehicle node serves: its namespace without the slash."""
    ns = node.get_namespace().strip("/")
    if not ns or "/" in ns:
        raise AgentConfigError(
            f"{node.get_name()}: must run in a vehicle namespace like /uav1 (got '{node.get_namespace()}'); "
            "use --ros-args -r __ns:=/uav1"
        )
    return ns


def share_clock(nodes: Sequence[Node]) -> None:
    """Drive every node's clock from the first node's /clock subscription.

    Each rclpy node with use_sim_time subscribes to /clock itself; a stack of 25
    nodes would take 25 callbacks per clock message. Node names, parameters and
    behaviour are unchanged; only the redundant subscriptions go. (rclpy keeps
    the TimeSource private; `_time_source` is the attribute rclpy 7 uses.)
    """
    src = getattr(nodes[0], "_time_source", None) if nodes else None
    if src is None or not src.ros_time_is_active:
        return
    for n in nodes[1:]:
        ts = getattr(n, "_time_source", None)
        if ts is None or not ts.ros_time_is_active:
            continue
        ts.ros_time_is_active = False  # drops this node's own /clock subscription
        src.attach_clock(n.get_clock())


#: the executor when UAV_EXECUTOR is not set (docs/runtime.md: measured delivery and cost)
DEFAULT_EXECUTOR = "single"
#: parameters given to every node of the process (the type-description service: one service per node)
NODE_DEFAULTS = ["--ros-args", "-p", "start_type_description_service:=false", "--"]


def executor_kind() -> str:
    kind = os.environ.get("UAV_EXECUTOR", "").strip() or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise AgentConfigError(f"UAV_EXECUTOR={kind!r}: one of {', '.join(EXECUTORS)}")
    return kind


def _init(args: Sequence[str] | None) -> None:
    argv = list(sys.argv if args is None else args)
    cli.init([*argv[:1], *NODE_DEFAULTS, *argv[1:]], help_argv=argv)  # first: the command line's own values win


def _spin(nodes: list[Node]) -> int:
    Hosting(nodes)  # containment, /diagnostics, trimmed entities, shared team topics
    executor = make_executor(executor_kind())
    for n in nodes:
        executor.add_node(n)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A SIGTERM that lands while the executor builds its wait set surfaces as an
        # RCLError on the now-invalid context: that is a shutdown, not a failure.
        if rclpy.ok():
            raise
    finally:
        for n in nodes:
            n.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


def _create(factories: Sequence[Callable[[], Node]], what: str) -> list[Node] | None:
    nodes: list[Node] = []
    try:
        for f in factories:
            nodes.append(f())
    except (AgentConfigError, ConfigError, ValueError) as exc:
        print(f"[{what}] refusing to start: {exc}", file=sys.stderr, flush=True)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        return None
    for n in nodes:
        # Every subscription and service behind validate.check_message (non-physical input refused,
        # named, counted); a negative or absurd /clock is refused, not raised in rclpy's TimeSource.
        guard_node(n)
    return nodes


def run_agent(cls: NodeFactory, args: Sequence[str] | None = None) -> int:
    """Main of a single-agent executable."""
    _init(args)
    nodes = _create([cls], cls.__name__)
    return 2 if nodes is None else _spin(nodes)


def run_team(prog: str, classes: Sequence[NodeFactory], args: Sequence[str] | None = None) -> int:
    """Main of a team-level stack: each class once (namespace /team), in one process."""
    _init(args)
    nodes = _create(list(classes), prog)
    if nodes is None:
        return 2
    share_clock(nodes)
    return _spin(nodes)


def run_stack(prog: str, classes: Sequence[NodeFactory], args: Sequence[str] | None = None) -> int:
    """Main of a ``*_stack`` executable: every class, once per vehicle namespace."""
    argv = list(sys.argv if args is None else args)
    cli.exit_on_help(argv)  # the stack's agents' parameters, not only --vehicles
    user_args = rclpy.utilities.remove_ros_args(argv)[1:]
    parser = argparse.ArgumentParser(
        prog=prog, description=f"Host {', '.join(c.__name__ for c in classes)} for several vehicles."
    )
    parser.add_argument("--vehicles", required=True, help="comma-separated vehicle ids, e.g. uav1,uav2,uav3")
    opts = parser.parse_args(user_args)
    vehicles = [v.strip().strip("/") for v in opts.vehicles.split(",") if v.strip()]
    if not vehicles or len(set(vehicles)) != len(vehicles):
        parser.error(f"--vehicles needs distinct ids, got {opts.vehicles!r}")
    _init(argv)
    factories = [lambda c=c, v=v: c(namespace="/" + v) for v in vehicles for c in classes]
    nodes = _create(factories, prog)
    if nodes is None:
        return 2
    share_clock(nodes)
    return _spin(nodes)
