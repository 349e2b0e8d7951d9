"""Live view on a running pair team: /tf and /team/markers carry every vehicle, Foxglove streams them.

The pair team (tests/data/pair.yaml) through the bring-up with level 3 'full', as the demo starts its team:
level3_stack plans tests/data/live_view_mission.yaml (auto-approved: routes, an orbit) and its view_agent
draws it; foxglove_server streams the graph; a WebSocket client plays the Foxglove app.
"""

from __future__ import annotations

import asyncio
import json
import math
import struct

import pytest

from helpers.ros_harness import start_pair_team

VEHICLES = ("uav1", "uav2")
FOXGLOVE_PORT = 25101  # this test's port (the issue-15 range 25000-25999)


@pytest.fixture()
def live_team(launcher, probe):
    """The pair team as the demo starts a team: the bring-up, level 3 'full' (level3_stack hosts view_agent)."""
    start_pair_team(launcher, 1.0, "live_view_mission.yaml", "--level3", "full")
    launcher.run("uav_level3_planning", "foxglove_server", "-p", "use_sim_time:=true", "-p", f"port:={FOXGLOVE_PORT}",
                 name="fox")  # fmt: skip
    return launcher


def test_tf_and_markers_carry_every_vehicle(live_team, probe):
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import Marker, MarkerArray

    from uav_team_common import names
    from uav_team_msgs.msg import VehicleState

    tf = probe.subscribe(TFMessage, "/tf", 100)
    marks = probe.subscribe(MarkerArray, names.TEAM_MARKERS, names.COMMAND_QOS)
    states = {v: probe.subscribe(VehicleState, names.vehicle_topic(v, names.STATE), names.SENSOR_QOS) for v in VEHICLES}

    def tf_children() -> set[str]:
        return {t.child_frame_id for m in tf for t in m.transforms if t.header.frame_id == "map"}

    probe.spin_until(lambda: tf_children() >= {f"{v}/base_link" for v in VEHICLES} and all(states.values()), 90.0,
                     "map -> <id>/base_link of both, and their states")  # fmt: skip
    probe.spin_for(1.0)
    # each transform is that vehicle's estimate: the latest state within a few metres (15 m/s, 10 Hz TF)
    for v in VEHICLES:
        t = next(t for m in reversed(tf) for t in m.transforms if t.child_frame_id == f"{v}/base_link")
        s = min(states[v], key=lambda s: abs(_t(s.header.stamp) - _t(t.header.stamp)))
        assert abs(_t(s.header.stamp) - _t(t.header.stamp)) < 0.1, "the transform's stamp is no state's"
        p, q = s.pose.position, t.transform.translation
        assert math.dist((p.x, p.y, p.z), (q.x, q.y, q.z)) < 5.0, (v, p, q)
        r = t.transform.rotation
        assert abs(r.x**2 + r.y**2 + r.z**2 + r.w**2 - 1.0) < 1e-6

    def shown() -> dict[str, set[str]]:
        out: dict[str, set[str]] = {}
        for m in marks[-3:]:
            for k in m.markers:
                if k.action == Marker.ADD:
                    out.setdefault(k.ns, set()).add(k.text or str(k.id))
        return out

    want = {"vehicles", "vehicle_labels", "routes", "zones", "buildings", "targets", "formation"}
    probe.spin_until(lambda: want <= set(shown()), 60.0, f"markers of {sorted(want)}")
    last = marks[-1]
    vehicles = [k for k in last.markers if k.ns == "vehicles" and k.action == Marker.ADD]
    labels = {k.text.split()[0] for k in last.markers if k.ns == "vehicle_labels"}
    assert len(vehicles) == len(VEHICLES) and labels == set(VEHICLES), labels
    assert all(k.header.frame_id == "map" for k in last.markers)
    ring = next(k for k in last.markers if k.ns == "formation")
    radii = [math.hypot(p.x, p.y) for p in ring.points]  # t1 is at the origin
    assert min(radii) == pytest.approx(100.0, abs=0.5) and max(radii) == pytest.approx(100.0, abs=0.5)


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_foxglove_server_answers_a_websocket_client(live_team, probe):
    """A Foxglove client: serverInfo, the team's channels advertised, /team/markers and /tf decoded from CDR."""
    import websockets
    from rclpy.serialization import deserialize_message
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray

    async def session() -> dict:
        url = f"ws://127.0.0.1:{FOXGLOVE_PORT}"
        for _ in range(150):  # the server starts with its process: retry the connection for up to ~75 s
            try:
                ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"])
                break
            except OSError:
                await asyncio.sleep(0.5)
        else:
            raise TimeoutError(f"no Foxglove server on {url}")
        got: dict = {"channels": {}, "messages": {}, "time": 0}
        wanted = ("/team/markers", "/tf")
        subscribed: dict[int, str] = {}  # subscription id -> channel id
        since: dict[str, float] = {}  # topic -> when it was last subscribed
        loop = asyncio.get_running_loop()

        async def subscribe() -> None:
            # Subscribe to each wanted topic not yet received: once advertised, and again when the server answered
            # "unknown channel" or sent nothing on it for 15 s. Seen once in CI (load 4): foxglove-sdk answered the
            # subscription to a channel it had just advertised with "attempted to subscribe to unknown channel",
            # and nothing came for 90 s; a user's Foxglove panel would stay empty the same way (docs/live_view.md).
            subs = []
            for topic in wanted:
                ch = got["channels"].get(topic)
                if ch is None or topic in got["messages"]:
                    continue
                stale = loop.time() - since.get(topic, -1e9) > 15.0
                if ch["id"] in subscribed.values() and not stale:
                    continue
                sid = len(subscribed) + 1 + len(subs)
                subs.append({"id": sid, "channelId": ch["id"]})
                since[topic] = loop.time()
            for sub in subs:
                subscribed[sub["id"]] = sub["channelId"]
            if subs:
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

        async with ws:
            deadline = loop.time() + 90.0
            while loop.time() < deadline:
                try:
                    frame = await asyncio.wait_for(ws.recv(), 5.0)
                except TimeoutError:
                    await subscribe()
                    continue
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "serverInfo":
                        got["info"] = msg
                    elif msg.get("op") == "advertise":
                        for ch in msg["channels"]:
                            got["channels"][ch["topic"]] = ch
                        await subscribe()
                    elif msg.get("op") == "status" and "unknown channel" in str(msg.get("message", "")):
                        got.setdefault("status", []).append(msg["message"])
                        since.clear()  # every wanted topic not yet received is subscribed again
                        await subscribe()
                    continue
                op = frame[0]
                if op == 0x01:  # message data: subscription id, log time, CDR payload
                    sid, _t_ns = struct.unpack_from("<IQ", frame, 1)
                    topic = {c["id"]: t for t, c in got["channels"].items()}.get(subscribed.get(sid))
                    if topic is not None:
                        got["messages"].setdefault(topic, frame[13:])
                elif op == 0x02:  # time (the simulation's clock)
                    got["time"] = struct.unpack_from("<Q", frame, 1)[0]
                if set(wanted) <= set(got["messages"]) and got["time"] > 0:
                    break
        return got

    from uav_team_common import names

    # the team first (its start on a loaded 2-core machine took up to ~90 s), then the client's session
    probe.wait_for_message(MarkerArray, names.TEAM_MARKERS, names.COMMAND_QOS, 150.0,
                           where=lambda m: any(k.ns == "vehicles" for k in m.markers))  # fmt: skip
    got = asyncio.run(session())
    missing = {"/team/markers", "/tf"} - set(got["messages"])
    assert not missing, (
        f"no message on {sorted(missing)} within 90 s; channels {sorted(got['channels'])}; "
        f"server status {got.get('status', [])}"
    )
    assert "info" in got, "no serverInfo"
    assert "time" in got["info"].get("capabilities", []), got["info"]
    for topic in ("/tf", "/team/markers", "/team/plan", "/uav1/state", "/uav2/state"):
        assert topic in got["channels"], sorted(got["channels"])
        ch = got["channels"][topic]
        assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg", ch
    assert got["channels"]["/team/markers"]["schemaName"] == "visualization_msgs/msg/MarkerArray"
    assert got["time"] > 0, "no time message under use_sim_time"
    markers = deserialize_message(got["messages"]["/team/markers"], MarkerArray)
    assert {k.text.split()[0] for k in markers.markers if k.ns == "vehicle_labels"} == set(VEHICLES)
    tf = deserialize_message(got["messages"]["/tf"], TFMessage)
    assert {t.child_frame_id for t in tf.transforms} == {f"{v}/base_link" for v in VEHICLES}
