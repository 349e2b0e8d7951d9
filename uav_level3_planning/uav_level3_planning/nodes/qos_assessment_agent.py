"""qos_assessment_agent (/team): link latency, loss and rates per link; mission quality; alerts.

Subscribes  /<id>/comm/neighbors (NeighborTable: what each vehicle receives from the
            others - age, link quality, latency) and /<id>/state (VehicleState: the
            age of each vehicle's estimate) for every vehicle of `vehicles` and of
            the approved plan (/team/plan)
Publishes   /team/qos (LinkQualityArray) at `rate`: every directed link, the mission
            quality criterion and the alerts (each alert is also logged when it
            first appears)

Works the same on real radios: it uses only what the receivers measured.
Assessment core: uav_level3_planning/core/qos.py.
"""

from __future__ import annotations

from rclpy.node import Node

from uav_level1_vehicle.convert import stamp_to_s
from uav_level3_planning import names
from uav_level3_planning.core.qos import Observed, QosConfig, assess
from uav_team_common import validate as V
from uav_team_common.params import Param, declare, on_set, replaced, set_timer_rate
from uav_team_common.runtime import run_agent
from uav_team_msgs.msg import LinkQuality, LinkQualityArray, NeighborTable, TeamPlan, VehicleState

_D = QosConfig()
PARAMS = (
    Param("vehicles", [""], "Vehicles to assess besides those of the plan"),
    Param("rate", 1.0, "Rate of /team/qos", "Hz", 0.05, 50.0),
    Param("max_loss", _D.max_loss, "Link loss rate that raises an alert", "", 0.001, 1.0),
    Param("max_latency", _D.max_latency, "Link latency that raises an alert", "s", 0.001, 60.0),
    Param("max_age", _D.max_age, "Age of a neighbour's last broadcast beyond which the link is down", "s", 0.01, 600.0),
    Param("max_state_age", _D.max_state_age, "Age of a state estimate that raises an alert", "s", 0.01, 600.0),
    Param("broadcast_rate", _D.broadcast_rate, "Transmit rate of the communication agents", "Hz", 0.01, 1000.0),
)
#: Parameters `ros2 param set` applies while the node runs (on_set below); the rest are read-only.
LIVE = ("rate", "max_loss", "max_latency", "max_age", "max_state_age", "broadcast_rate")


class QosAssessmentAgent(Node):
    def __init__(self, namespace: str | None = "/team") -> None:
        super().__init__("qos_assessment_agent", namespace=namespace)
        p = declare(self, PARAMS, live=LIVE)
        self.cfg = QosConfig(
            max_loss=p["max_loss"], max_latency=p["max_latency"], max_age=p["max_age"],
            max_state_age=p["max_state_age"], broadcast_rate=p["broadcast_rate"],
        )  # fmt: skip
        self.cfg.validate()
        self.tables: dict[str, NeighborTable] = {}
        self.state_t: dict[str, float] = {}
        self.watched: set[str] = set()
        self.active_alerts: set[str] = set()
        self.pub = self.create_publisher(LinkQualityArray, names.TEAM_QOS, names.COMMAND_QOS)
        self.create_subscription(TeamPlan, names.TEAM_PLAN, self._on_plan, names.LATCHED_QOS)
        self._watch(v for v in p["vehicles"] if v)
        self._rate_timer = self.create_timer(1.0 / p["rate"], self._publish)
        on_set(
            self,
            PARAMS,
            {
                "rate": lambda v: set_timer_rate(self._rate_timer, v),
                "max_loss": lambda v: setattr(self, "cfg", replaced(self.cfg, max_loss=v)),
                "max_latency": lambda v: setattr(self, "cfg", replaced(self.cfg, max_latency=v)),
                "max_age": lambda v: setattr(self, "cfg", replaced(self.cfg, max_age=v)),
                "max_state_age": lambda v: setattr(self, "cfg", replaced(self.cfg, max_state_age=v)),
                "broadcast_rate": lambda v: setattr(self, "cfg", replaced(self.cfg, broadcast_rate=v)),
            },
        )

    def _watch(self, vehicles) -> None:
        for v in set(V.valid_ids(vehicles)) - self.watched:  # an empty or hostile id from a plan: left out
            self.watched.add(v)
            self.create_subscription(
                NeighborTable, names.vehicle_topic(v, names.COMM_NEIGHBORS), self._on_table, names.SENSOR_QOS
            )
            self.create_subscription(
                VehicleState, names.vehicle_topic(v, names.STATE), self._on_state, names.SENSOR_QOS
            )
        V.guard_node(self)  # the new subscriptions behind the input checks too

    def _on_plan(self, plan: TeamPlan) -> None:
        self._watch(a.vehicle_id for a in plan.assignments)

    def _on_table(self, m: NeighborTable) -> None:
        self.tables[m.vehicle_id] = m

    def _on_state(self, m: VehicleState) -> None:
        self.state_t[m.vehicle_id] = stamp_to_s(m.header.stamp)

    def _publish(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        obs = []
        for owner, table in self.tables.items():
            table_age = max(0.0, now - stamp_to_s(table.header.stamp))
            for n in table.neighbors:
                obs.append(Observed(n.vehicle_id, owner, n.age + table_age, n.link_quality, n.latency))
        ages = {v: max(0.0, now - t) for v, t in self.state_t.items()}
        a = assess(self.watched, obs, ages, self.cfg)
        m = LinkQualityArray(mission_quality=a.mission_quality, alerts=list(a.alerts))
        m.header.stamp = self.get_clock().now().to_msg()
        m.links = [
            LinkQuality(
                from_id=lk.from_id,
                to_id=lk.to_id,
                latency_mean=lk.latency_mean,
                latency_max=lk.latency_mean,
                loss_rate=lk.loss_rate,
                rate=lk.rate,
                bandwidth=float("nan"),
                connected=lk.connected,
            )  # fmt: skip
            for lk in a.links
        ]
        self.pub.publish(m)
        for alert in set(a.alerts) - self.active_alerts:
            self.get_logger().warn(f"QoS alert: {alert}")
        for gone in self.active_alerts - set(a.alerts):
            self.get_logger().info(f"QoS alert cleared: {gone}")
        self.active_alerts = set(a.alerts)


def main(args=None) -> int:
    return run_agent(QosAssessmentAgent, args)
