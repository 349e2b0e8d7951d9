"""Command-line front of every agent executable: `--help`, and one-line errors for bad arguments.

`init(args)` stands in for `rclpy.init(args=args)` in the entry points (runtime.py, sim_bridge):
- `-h` / `--help` before `--ros-args` prints the executable's usage, its parameters (from the
  node modules' PARAMS and LIVE: default, unit, range, live or read-only) and an example, and
  exits 0 without starting ROS;
- an argument rcl refuses (an unknown `--ros-args` flag, a `-p` rule that does not parse, a bad
  remap) exits 2 with one line naming it, instead of rcl's error line and a Python traceback.

The executable is found from sys.argv[0] among the workspace's console_scripts, so no entry
point has to pass anything. Never imports anything that starts ROS.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
import tempfile
from collections.abc import Sequence
from importlib import metadata
from types import ModuleType
from typing import Any

HELP_FLAGS = ("-h", "--help")


def _user_args(argv: Sequence[str]) -> list[str]:
    """The arguments before --ros-args (argv[0] excluded)."""
    out = []
    for a in argv[1:]:
        if a == "--ros-args":
            break
        out.append(a)
    return out


def _entry_module(exe: str) -> tuple[str, ModuleType] | None:
    """(package, module) of the console_scripts entry point named `exe`."""
    for ep in metadata.entry_points(group="console_scripts"):
        if ep.name == exe and ep.module.startswith("uav_"):
            try:
                return ep.module.split(".")[0], importlib.import_module(ep.module)
            except ImportError:
                return None
    return None


def _node_modules(mod: ModuleType) -> list[ModuleType]:
    """The modules whose PARAMS the executable declares: its own, or a stack's agents'."""
    if hasattr(mod, "PARAMS"):
        return [mod]
    seen: list[ModuleType] = []
    for obj in vars(mod).values():
        if inspect.isclass(obj):
            m = sys.modules.get(obj.__module__)
            if m is not None and hasattr(m, "PARAMS") and m not in seen:
                seen.append(m)
    return seen


def _fmt_default(v: Any) -> str:
    return repr(v) if not isinstance(v, str) else (f'"{v}"' if v else '""')


def help_text(exe: str, pkg: str, mod: ModuleType) -> str:
    doc = (mod.__doc__ or "").strip()
    mods = _node_modules(mod)
    per_vehicle = any("vehicle_id_of(self)" in inspect.getsource(m) for m in mods)
    stack = exe.endswith("_stack")
    ns = " -r __ns:=/uav1" if per_vehicle and not stack else ""
    vehicles = " --vehicles uav1,uav2" if stack and per_vehicle else ""
    lines = [f"usage: ros2 run {pkg} {exe}{vehicles} [--ros-args{ns} -p NAME:=VALUE ... | --params-file FILE]", ""]
    if doc:
        lines += [doc, ""]
    example_param = None
    for m in mods:
        live = set(getattr(m, "LIVE", ()))
        agent = m.__name__.rsplit(".", 1)[-1]
        lines.append(f"Parameters of {agent} ([live]: `ros2 param set` applies it; [read-only]: at start only):")
        for p in m.PARAMS:
            rng = ""
            if p.min is not None or p.max is not None:
                lo = p.min if p.min is not None else "-inf"
                hi = p.max if p.max is not None else "inf"
                rng = f", range [{lo}, {hi}]"
            unit = f" {p.unit}" if p.unit else ""
            mark = "live" if p.name in live else "read-only"
            lines.append(f"  {p.name} = {_fmt_default(p.default)}{unit}{rng} [{mark}]")
            lines.append(f"      {p.description}")
            if example_param is None and isinstance(p.default, float) and not isinstance(p.default, bool):
                example_param = p
        cfg = f"{pkg}/config/{agent}.yaml"
        lines += [f"  (all of them, as a --params-file: share/{cfg})", ""]
    ex = f"ros2 run {pkg} {exe}{vehicles} --ros-args{ns}"
    if example_param is not None:
        ex += f" -p {example_param.name}:={example_param.default!r}"
    if per_vehicle or stack:
        ex += " -p use_sim_time:=true"
    lines += ["Example:", f"  {ex}"]
    return "\n".join(lines) + "\n"


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    for cut in (", at /", " at /"):
        if cut in text:
            text = text[: text.index(cut)]
    if type(exc).__name__ == "UnknownROSArgsError":
        return f"unknown --ros-args argument(s) {text}"
    return text


def exit_on_help(argv: Sequence[str] | None = None) -> None:
    """With -h/--help before --ros-args: print the executable's help and exit 0.

    Without: an unknown --ros-args flag exits 2 with one line.
    """
    argv = list(sys.argv if argv is None else argv)
    exe = os.path.basename(argv[0]) if argv else "agent"
    if not any(a in HELP_FLAGS for a in _user_args(argv)):
        import rclpy.utilities

        try:  # what a stack's own argument parsing meets first
            rclpy.utilities.remove_ros_args(argv)
        except Exception as exc:
            print(f"{exe}: bad arguments: {_one_line(exc)} (see `{exe} --help`)", file=sys.stderr, flush=True)
            raise SystemExit(2) from None
        return
    found = _entry_module(exe)
    if found is None:
        print(f"{exe}: no help found (not a console_scripts entry point of this workspace)")
    else:
        sys.stdout.write(help_text(exe, *found))
    sys.stdout.flush()
    raise SystemExit(0)


def init(args: Sequence[str] | None = None, help_argv: Sequence[str] | None = None) -> None:
    """rclpy.init(args=args), after --help, with bad ROS arguments as one line and exit status 2.

    help_argv: the command line as the user gave it, if `args` has more in front of it.
    """
    import rclpy

    argv = list(sys.argv if args is None else args)
    exit_on_help(help_argv if help_argv is not None else argv)
    exe = os.path.basename(argv[0]) if argv else "agent"
    # rcl prints its own "[ERROR] [rcl]: Failed to parse global arguments" to fd 2: hold fd 2
    # while it parses, and show it only if init succeeds (then it was not an error line).
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            rclpy.init(args=argv)
            error = None
        except Exception as exc:  # RCLError, UnknownROSArgsError, ValueError: all the same to a user
            error = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        if error is None:
            held.seek(0)
            sys.stderr.write(held.read().decode(errors="replace"))
            return
    print(f"{exe}: bad arguments: {_one_line(error)} (see `{exe} --help`)", file=sys.stderr, flush=True)
    raise SystemExit(2)
