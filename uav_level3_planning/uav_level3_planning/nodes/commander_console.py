"""commander_console (level 3, /team): the commander's web console, served on loopback.

    ros2 run uav_level3_planning commander_console --ros-args -p use_sim_time:=true -p port:=8080
    # then open http://127.0.0.1:8080/ in a browser on the same machine

The page shows the map (vehicles, routes, zones, targets, tracks) live, the
proposed plan as a table beside the current one, approve / reject with a
comment, free comments onto the timeline, abort, the task progress, faults,
QoS alerts and advice as they come, and the timeline (docs/console.md).
It uses the same services, action and topics as the CLI (commander.py):
/team/submit_mission, /team/approve_plan, /team/execute_mission (an approved
plan is executed through the action, whose feedback is the progress; abort
cancels it: every vehicle holds), /team/plan, /<id>/state, /<id>/mission/status,
/<id>/fdi/faults, /team/qos, /team/performance, /team/tracks, /team/situation.

HTTP (standard library, docs/console.md says why): GET / (the page), GET
/api/state (JSON snapshot, polled by the page twice a second), POST /api/submit
{mission_file}, /api/decide {approve, comment, plan_id, revision}, /api/comment
{text}, /api/abort. Every ROS call is made by the node's executor thread; the
HTTP thread waits for its answer at most `call_timeout` s. Binds `host`
(127.0.0.1: this machine only) and `port` (0 = any free port; logged).
"""

from __future__ import annotations

import json
import math
import os
import queue
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from rclpy.action import ActionClient
from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.console_page import PAGE
from uav_level3_planning.core.console_model import ConsoleModel, PlanView, TaskRow, VehicleLive
from uav_level3_planning.core.mission import ConfigError, load_mission
from uav_team_common.params import Param, declare
from uav_team_common.runtime import AgentConfigError, run_agent
from uav_team_msgs.action import ExecuteMission
from uav_team_msgs.msg import (
    FaultReport,
    LinkQualityArray,
    SituationPicture,
    TaskStatus,
    TeamPerformance,
    TeamPlan,
    TrackArray,
    VehicleState,
    Zone,
)
from uav_team_msgs.srv import ApprovePlan, SubmitMission

PARAMS = (
    Param("host", "127.0.0.1", "Address the console binds (127.0.0.1 = this machine only)"),
    Param("port", 8080, "TCP port of the console (0 = any free port, logged)", "", 0, 65535),
    Param("vehicles", [""], "Vehicles to show besides those of the plan and those discovered"),
    Param("call_timeout", 10.0, "How long a button waits for the team's answer", "s", 0.5, 120.0),
    Param("auto_execute", True, "Execute an approved plan through /team/execute_mission (progress, abort)"),
    Param("max_events", 500, "Timeline length kept", "", 10, 100000),
)
PLAN_STATE = {v: k[6:].lower() for k, v in vars(TeamPlan).items() if k.startswith("STATE_") and isinstance(v, int)}
TASK_STATE = {v: k[6:].lower() for k, v in vars(TaskStatus).items() if k.startswith("STATE_") and isinstance(v, int)}
FAULT = {v: k[6:].lower() for k, v in vars(FaultReport).items() if k.startswith("FAULT_") and isinstance(v, int)}
SEVERITY = {v: k[9:].lower() for k, v in vars(FaultReport).items() if k.startswith("SEVERITY_") and isinstance(v, int)}
ZONE_KIND = {Zone.KIND_NO_FLY: "no_fly", Zone.KIND_HAZARD: "hazard", Zone.KIND_BUILDING: "building"}
_STATE_TOPIC = re.compile(r"^/([A-Za-z][A-Za-z0-9_]*)/state$")
MAX_BODY = 64 * 1024


def plan_view(p: TeamPlan) -> PlanView:
    rows = []
    for a in p.assignments:
        if not a.tasks:
            rows.append(TaskRow(a.vehicle_id, "-", "(hold)", "", "no task"))
        for t in a.tasks:
            detail = []
            if t.formation.law:
                detail.append(f"{t.formation.law} with {','.join(t.formation.members)} R={t.radius:g} m")
            if t.target_id:
                detail.append(f"target {t.target_id}")
            route = tuple((q.x, q.y) for q in t.route if math.isfinite(q.x) and math.isfinite(q.y))
            if t.type == "survey_area":
                detail.append(f"{len(t.area)}-gon, {len(t.route)} route points")
            elif len(route) > 1:
                length = sum(math.dist(u, w) for u, w in zip(route, route[1:], strict=False))
                detail.append(f"route {length:.0f} m")
            if t.duration > 0:
                detail.append(f"{t.duration:g} s")
            where = f"({t.point.x:.0f}, {t.point.y:.0f})"
            rows.append(TaskRow(a.vehicle_id, t.task_id, t.type, where, "; ".join(detail), route))
    return PlanView(p.plan_id, p.revision, PLAN_STATE.get(p.state, str(p.state)), p.reason, p.total_cost, tuple(rows))


def mission_world(path: str) -> tuple[list[dict], list[dict]]:
    m = load_mission(path)
    zones = [{"id": z.id, "kind": z.kind, "polygon": [list(q) for q in z.polygon], "center": list(z.center),
              "radius": z.radius} for z in m.zones]  # fmt: skip
    targets = [{"id": t.id, "x": t.position[0], "y": t.position[1]} for t in m.targets]
    return zones, targets


class CommanderConsole(Node):
    def __init__(self, namespace: str | None = "/team", **node_kwargs) -> None:
        super().__init__("commander_console", namespace=namespace, **node_kwargs)  # e.g. context= (tests)
        p = declare(self, PARAMS)
        self.call_timeout = p["call_timeout"]
        self.auto_execute = p["auto_execute"]
        self.model = ConsoleModel(max_events=p["max_events"])
        self.jobs: queue.Queue = queue.Queue()
        self.watched: set[str] = set()
        self.goal = None  # ClientGoalHandle of the ExecuteMission goal we sent
        self.goal_for: tuple[str, int] | None = None
        self.plan: TeamPlan | None = None
        self.cli_submit = self.create_client(SubmitMission, names.SUBMIT_MISSION_SRV)
        self.cli_approve = self.create_client(ApprovePlan, names.APPROVE_PLAN_SRV)
        self.action = ActionClient(self, ExecuteMission, names.EXECUTE_MISSION_ACTION)
        self.create_subscription(TeamPlan, names.TEAM_PLAN, self._on_plan, names.LATCHED_QOS)
        self.create_subscription(LinkQualityArray, names.TEAM_QOS, self._on_qos, names.COMMAND_QOS)
        self.create_subscription(TeamPerformance, names.TEAM_PERFORMANCE, self._on_perf, names.COMMAND_QOS)
        self.create_subscription(TrackArray, names.TEAM_TRACKS, self._on_tracks, names.COMMAND_QOS)
        self.create_subscription(SituationPicture, names.TEAM_SITUATION, self._on_situation, names.COMMAND_QOS)
        self._watch(v for v in p["vehicles"] if v)
        self.create_timer(0.05, self._run_jobs)
        self.create_timer(2.0, self._discover)
        try:
            self.http = ThreadingHTTPServer((p["host"], p["port"]), _handler(self))
        except OSError as e:
            raise AgentConfigError(f"cannot serve the console on {p['host']}:{p['port']}: {e}") from e
        self.http.daemon_threads = True
        self.port = self.http.server_address[1]
        threading.Thread(target=self.http.serve_forever, name="console-http", daemon=True).start()
        self.get_logger().info(f"commander console on http://{p['host']}:{self.port}/")

    def destroy_node(self) -> None:
        self.http.shutdown()
        self.http.server_close()
        super().destroy_node()

    # -- clock --------------------------------------------------------------------------------------------
    def _t(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- topics -------------------------------------------------------------------------------------------
    def _watch(self, vehicles) -> None:
        for v in set(vehicles) - self.watched:
            self.watched.add(v)
            self.create_subscription(
                VehicleState, names.vehicle_topic(v, names.STATE), self._on_state, names.SENSOR_QOS
            )
            self.create_subscription(TaskStatus, names.vehicle_topic(v, names.MISSION_STATUS), self._on_status,
                                     names.COMMAND_QOS)  # fmt: skip
            self.create_subscription(FaultReport, names.vehicle_topic(v, names.FDI_FAULTS), self._on_fault,
                                     names.EVENT_QOS)  # fmt: skip

    def _discover(self) -> None:
        found = []
        for topic, types in self.get_topic_names_and_types():
            m = _STATE_TOPIC.match(topic)
            if m and "uav_team_msgs/msg/VehicleState" in types:
                found.append(m.group(1))
        self._watch(found)

    def _on_state(self, m: VehicleState) -> None:
        p = m.pose.position
        self.model.on_state(VehicleLive(m.vehicle_id, p.x, p.y, p.z, m.yaw, m.groundspeed, stamp_to_s(m.header.stamp),
                                        m.gps_valid))  # fmt: skip

    def _on_plan(self, m: TeamPlan) -> None:
        self.plan = m
        self._watch(a.vehicle_id for a in m.assignments if a.vehicle_id)
        self.model.on_plan(plan_view(m), self._t(), time.time())
        if self.auto_execute and m.state == TeamPlan.STATE_APPROVED and self.goal_for != (m.plan_id, m.revision):
            if self.goal is None:
                self._send_goal(m)

    def _on_status(self, m: TaskStatus) -> None:
        self.model.on_task_status(m.vehicle_id, m.task_id, TASK_STATE.get(m.state, str(m.state)), m.progress,
                                  m.current_order, m.message, self._t(), time.time())  # fmt: skip

    def _on_fault(self, m: FaultReport) -> None:
        self.model.on_fault(m.vehicle_id, FAULT.get(m.fault, str(m.fault)), m.active, SEVERITY.get(m.severity, ""),
                            m.description, self._t(), time.time())  # fmt: skip

    def _on_qos(self, m: LinkQualityArray) -> None:
        self.model.on_alerts(list(m.alerts), self._t(), time.time())

    def _on_perf(self, m: TeamPerformance) -> None:
        self.model.on_advice(list(m.recommendations), self._t(), time.time())

    def _on_tracks(self, m: TrackArray) -> None:
        tracks = [{"id": t.track_id, "x": t.position.x, "y": t.position.y,
                   "sigma": math.sqrt(max(t.position_covariance[0] + t.position_covariance[4], 0.0) / 2)}
                  for t in m.tracks if math.isfinite(t.position.x) and math.isfinite(t.position.y)]  # fmt: skip
        self.model.set_world(tracks=tracks)

    def _on_situation(self, m: SituationPicture) -> None:
        if m.zones and not self.model.zones:
            zones = [{"id": z.zone_id, "kind": ZONE_KIND.get(z.kind, "hazard"), "polygon": [[q.x, q.y] for q in z.polygon],
                      "center": [z.center.x, z.center.y], "radius": z.radius} for z in m.zones]  # fmt: skip
            self.model.set_world(zones=zones)

    # -- the action ---------------------------------------------------------------------------------------
    def _send_goal(self, plan: TeamPlan) -> None:
        if not self.action.server_is_ready():
            self.model.note(self._t(), time.time(), f"{names.EXECUTE_MISSION_ACTION} not available: plan approved "
                            "but its execution is not followed", "error", "warn")  # fmt: skip
            return
        self.goal_for = (plan.plan_id, plan.revision)
        fut = self.action.send_goal_async(
            ExecuteMission.Goal(plan_id=plan.plan_id), feedback_callback=self._on_feedback
        )
        fut.add_done_callback(self._on_goal_response)

    def _on_goal_response(self, fut) -> None:
        gh = fut.result()
        if not gh.accepted:
            self.model.note(self._t(), time.time(), "execute_mission refused the goal", "error", "warn")
            return
        self.goal = gh
        self.model.note(self._t(), time.time(), f"executing plan {self.goal_for[0]} (execute_mission goal accepted)",
                        "plan")  # fmt: skip
        gh.get_result_async().add_done_callback(self._on_result)

    def _on_feedback(self, fb) -> None:
        f = fb.feedback
        self.model.on_progress(plan_id=f.plan_id, revision=f.revision, progress=f.progress,
                               tasks_completed=f.tasks_completed, tasks_total=f.tasks_total, done=False)  # fmt: skip

    def _on_result(self, fut) -> None:
        r = fut.result().result
        self.goal = None
        self.model.on_progress(progress=1.0 if r.success else None, tasks_completed=r.tasks_completed,
                               tasks_total=r.tasks_total, done=True, success=r.success, message=r.message)  # fmt: skip
        self.model.note(
            self._t(), time.time(), f"execution ended: {r.message}", "plan", "info" if r.success else "warn"
        )

    # -- commander actions (from the HTTP thread, run by the executor) ---------------------------------------
    def submit(self, body: dict) -> dict:
        path = body.get("mission_file")
        if not isinstance(path, str) or not path.strip():
            return {"ok": False, "message": "give mission_file: the path of a mission YAML"}
        path = os.path.abspath(os.path.expanduser(path.strip()))
        if not os.path.isfile(path):
            return {"ok": False, "message": f"no such mission file: {path}"}
        res = self._call(self.cli_submit, SubmitMission.Request(mission_file=path), names.SUBMIT_MISSION_SRV)
        if isinstance(res, str):
            return {"ok": False, "message": res}
        self.model.note(
            self._t(), time.time(), f"submitted {path}: {res.message}", level="info" if res.accepted else "warn"
        )
        if res.accepted:
            try:
                zones, targets = mission_world(path)
                self.model.set_world(zones=zones, targets=targets)
            except (ConfigError, OSError) as e:  # the planner accepted it, so this is unexpected: say it
                self.model.note(
                    self._t(), time.time(), f"the map cannot show the mission's zones: {e}", "error", "warn"
                )
            self.model.mission_file = path
        return {"ok": bool(res.accepted), "message": res.message, "plan_id": res.plan_id}

    def decide(self, body: dict) -> dict:
        approve = body.get("approve")
        comment = body.get("comment", "")
        if not isinstance(approve, bool) or not isinstance(comment, str) or len(comment) > 1000:
            return {"ok": False, "message": "give approve (true/false) and a comment of at most 1000 characters"}
        snap = self.model.proposed
        if snap is None:
            return {"ok": False, "message": "no plan awaits approval"}
        plan_id, revision = body.get("plan_id", snap.plan_id), body.get("revision", snap.revision)
        if not isinstance(plan_id, str) or not isinstance(revision, int) or isinstance(revision, bool):
            return {"ok": False, "message": "plan_id must be a string and revision an integer"}
        req = ApprovePlan.Request(plan_id=plan_id, revision=revision, approve=approve, comment=comment)
        res = self._call(self.cli_approve, req, names.APPROVE_PLAN_SRV)
        if isinstance(res, str):
            return {"ok": False, "message": res}
        what = "approved" if approve else "rejected"
        self.model.note(self._t(), time.time(), f"commander {what} {plan_id} r{revision}"
                        f"{f' ({comment})' if comment else ''}: {res.message}")  # fmt: skip
        return {"ok": bool(res.success), "message": res.message}

    def comment(self, body: dict) -> dict:
        text = body.get("text")
        if not isinstance(text, str) or not text.strip() or len(text) > 1000:
            return {"ok": False, "message": "give text: 1 to 1000 characters"}
        self.model.note(self._t(), time.time(), f"comment: {text.strip()}")
        self.get_logger().info(f"commander comment: {text.strip()}")
        return {"ok": True, "message": "noted"}

    def abort(self, body: dict) -> dict:
        done = threading.Event()
        box: dict = {}

        def job() -> None:
            gh = self.goal
            if gh is None:
                box["r"] = {"ok": False, "message": "no plan is executing through the console (nothing to abort)"}
                done.set()
                return
            fut = gh.cancel_goal_async()

            def cancelled(f) -> None:
                n = len(f.result().goals_canceling)
                box["r"] = {"ok": n > 0, "message": "abort sent: execution stops, every vehicle holds" if n
                            else "the executor refused the cancel"}  # fmt: skip
                done.set()

            fut.add_done_callback(cancelled)

        self.jobs.put(job)
        if not done.wait(self.call_timeout):
            return {"ok": False, "message": f"no answer to the abort within {self.call_timeout:g} s"}
        self.model.note(self._t(), time.time(), f"commander abort: {box['r']['message']}", level="warn")
        return box["r"]

    def _call(self, client, req, name: str):
        """Call a service from the executor thread; the response, or a string saying what went wrong."""
        done = threading.Event()
        box: dict = {}

        def job() -> None:
            if not client.service_is_ready():
                box["r"] = f"{name} is not available (is mission_planning_agent running in this ROS domain?)"
                done.set()
                return
            fut = client.call_async(req)
            fut.add_done_callback(lambda f: (box.__setitem__("r", f.result()), done.set()))

        self.jobs.put(job)
        if not done.wait(self.call_timeout):
            return f"{name} did not answer within {self.call_timeout:g} s"
        return box["r"]

    def _run_jobs(self) -> None:
        while True:
            try:
                job = self.jobs.get_nowait()
            except queue.Empty:
                return
            job()


def _handler(node: CommanderConsole):
    routes = {"/api/submit": node.submit, "/api/decide": node.decide, "/api/comment": node.comment,
              "/api/abort": node.abort}  # fmt: skip

    class Handler(BaseHTTPRequestHandler):
        server_version = "uav-commander-console"

        def log_message(self, fmt, *args) -> None:  # requests are not logged one by one (the page polls)
            pass

        def _send(self, code: int, body: bytes, ctype: str) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, code: int, obj) -> None:
            self._send(code, json.dumps(obj).encode(), "application/json")

        def do_GET(self) -> None:
            path = self.path.split("?", 1)[0]
            if path in ("/", "/index.html"):
                self._send(200, PAGE.encode(), "text/html; charset=utf-8")
            elif path == "/api/state":
                self._json(200, node.model.snapshot())
            else:
                self._json(404, {"ok": False, "message": f"no such page: {path}"})

        def do_POST(self) -> None:
            fn = routes.get(self.path)
            if fn is None:
                self._json(404, {"ok": False, "message": f"no such action: {self.path}"})
                return
            try:
                n = int(self.headers.get("Content-Length", "0"))
            except ValueError:
                n = -1
            if not 0 <= n <= MAX_BODY:
                self._json(400, {"ok": False, "message": f"the body must be JSON of at most {MAX_BODY} bytes"})
                return
            try:
                body = json.loads(self.rfile.read(n) or b"{}")
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                self._json(400, {"ok": False, "message": f"the body is not JSON: {e}"})
                return
            if not isinstance(body, dict):
                self._json(400, {"ok": False, "message": "the body must be a JSON object"})
                return
            r = fn(body)
            self._json(200 if r.get("ok") else 409, r)

    return Handler


def main(args=None) -> int:
    return run_agent(CommanderConsole, args)
