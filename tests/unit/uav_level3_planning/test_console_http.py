"""commander_console in-process: the HTTP interface refuses hostile input with a reason and answers without a team."""

from __future__ import annotations

import json
import os
import threading
import urllib.error
import urllib.request

import pytest

rclpy = pytest.importorskip("rclpy")


@pytest.fixture(scope="module")
def console():
    from rclpy.executors import SingleThreadedExecutor

    from uav_level3_planning.nodes.commander_console import CommanderConsole

    ctx = rclpy.Context()  # its own context: the session's probe node may be alive in the default one
    rclpy.init(args=["--ros-args", "-p", "port:=0", "-p", "call_timeout:=1.0"], context=ctx,
               domain_id=int(os.environ.get("UAV_TEST_DOMAIN_ID", "0")))  # fmt: skip
    node = CommanderConsole(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()
    t = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)], daemon=True)
    t.start()
    yield f"http://127.0.0.1:{node.port}"
    stop.set()
    t.join(5.0)
    ex.remove_node(node)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _req(url: str, body: bytes | None = None, method: str = "POST") -> tuple[int, dict | str]:
    r = urllib.request.Request(url, data=body, method=method, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(r, timeout=10) as resp:
            code, text = resp.status, resp.read().decode()
    except urllib.error.HTTPError as e:
        code, text = e.code, e.read().decode()
    try:
        return code, json.loads(text)
    except json.JSONDecodeError:
        return code, text


def test_page_and_state_are_served(console):
    code, page = _req(console + "/", method="GET")
    assert code == 200 and "commander console" in page and 'data-testid="approve"' in page
    code, state = _req(console + "/api/state", method="GET")
    assert code == 200 and state["proposed"] is None and state["vehicles"] == []


@pytest.mark.parametrize(
    "path, body, code, says",
    [
        ("/api/submit", b"not json", 400, "not JSON"),
        ("/api/submit", b"[1, 2]", 400, "JSON object"),
        ("/api/submit", b"{}", 409, "mission_file"),
        ("/api/submit", json.dumps({"mission_file": "/no/such/file.yaml"}).encode(), 409, "no such mission file"),
        ("/api/submit", json.dumps({"mission_file": 42}).encode(), 409, "mission_file"),
        ("/api/decide", json.dumps({"approve": "yes"}).encode(), 409, "approve (true/false)"),
        ("/api/decide", json.dumps({"approve": True}).encode(), 409, "no plan awaits approval"),
        ("/api/decide", json.dumps({"approve": True, "comment": "x" * 1001}).encode(), 409, "1000 characters"),
        ("/api/comment", json.dumps({"text": ""}).encode(), 409, "1 to 1000"),
        ("/api/abort", b"{}", 409, "nothing to abort"),
        ("/api/launch_missiles", b"{}", 404, "no such action"),
    ],
)
def test_hostile_requests_are_refused_with_a_reason(console, path, body, code, says):
    got, answer = _req(console + path, body)
    assert got == code and says in answer["message"] and answer["ok"] is False, answer


def test_an_oversized_body_is_refused_unread(console):
    got, answer = _req(console + "/api/comment", b"{" + b" " * (70 * 1024) + b"}")
    assert got == 400 and "65536 bytes" in answer["message"]


def test_without_a_team_a_submit_says_so_and_a_comment_is_noted(console):
    from pathlib import Path

    mission = Path(__file__).resolve().parents[2] / "data" / "live_view_mission.yaml"
    got, answer = _req(console + "/api/submit", json.dumps({"mission_file": str(mission)}).encode())
    assert got == 409 and "not available" in answer["message"], answer
    got, answer = _req(console + "/api/comment", json.dumps({"text": "wind picking up"}).encode())
    assert got == 200 and answer["ok"]
    _, state = _req(console + "/api/state", method="GET")
    assert state["events"][-1]["text"] == "comment: wind picking up"
