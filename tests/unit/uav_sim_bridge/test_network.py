"""Network emulator core: loss, latency, range, partitions, bandwidth, determinism, statistics."""

from __future__ import annotations

import math

import pytest

from uav_sim_bridge.network import (
    BANDWIDTH,
    LINK_DOWN,
    LOSS,
    PARTITION,
    RANGE,
    LinkModel,
    NetworkModel,
    PartitionWindow,
    parse_groups,
    parse_schedule,
    separates,
)

VEHICLES = ("uav1", "uav2", "uav3", "uav4")
ORIGIN = (0.0, 0.0, 100.0)


def advance(model: NetworkModel, t: float) -> list:
    """Deliver everything due up to t, each message at exactly its scheduled time."""
    out = []
    while (nxt := model.next_due()) is not None and nxt <= t:
        out += model.due(nxt)
    return out


def broadcast_rounds(model: NetworkModel, n: int, period: float, size: int = 120, senders=VEHICLES) -> tuple:
    """n broadcasts, round robin over the senders every `period` s; (deliveries, link offers, t_end)."""
    deliveries, offers = [], 0
    for k in range(n):
        t = k * period
        deliveries += advance(model, t)
        s = senders[k % len(senders)]
        offers += len(model.vehicles) - 1
        model.offer(s, t, ORIGIN, size, payload=(s, k))
    t_end = n * period + 60.0
    deliveries += advance(model, t_end)
    return deliveries, offers, t_end


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_measured_loss_and_latency_match_the_configured_values_within_10_percent_over_1000_messages(seed):
    loss, mean, jitter = 0.2, 0.1, 0.05
    link = LinkModel(loss=loss, latency_mean=mean, latency_jitter=jitter)
    model = NetworkModel(link, seed=seed, vehicles=VEHICLES, stats_window=1e6)
    deliveries, offers, t_end = broadcast_rounds(model, 1000, 0.01)
    assert offers == 3000  # 1000 broadcasts, each to the 3 other vehicles
    latencies = [d.deliver_at - d.offered_at for d in deliveries]
    measured_loss = 1.0 - len(deliveries) / offers
    measured_latency = sum(latencies) / len(latencies)
    assert measured_loss == pytest.approx(loss, rel=0.10)
    assert measured_latency == pytest.approx(mean, rel=0.10)
    assert mean - jitter - 1e-12 <= min(latencies) and max(latencies) <= mean + jitter + 1e-12
    # The statistics report the same numbers, link by link and in total.
    stats = model.link_stats(t_end)
    assert len(stats) == 12
    assert sum(s.offered for s in stats) == offers and sum(s.delivered for s in stats) == len(deliveries)
    assert sum(s.dropped[LOSS] for s in stats) == offers - len(deliveries)
    for s in stats:
        assert s.loss_rate == pytest.approx(s.dropped[LOSS] / s.offered)
        assert s.latency_mean == pytest.approx(mean, rel=0.10)
        assert s.latency_max <= mean + jitter + 1e-12
    weighted = sum(s.latency_mean * s.delivered for s in stats) / len(deliveries)
    assert weighted == pytest.approx(measured_latency)


def test_no_loss_and_no_latency_is_a_wire_and_total_loss_delivers_nothing():
    wire = NetworkModel(LinkModel(), vehicles=VEHICLES)
    assert wire.offer("uav1", 2.0, ORIGIN, 50) == [("uav2", 2.0), ("uav3", 2.0), ("uav4", 2.0)]
    assert [(d.receiver, d.payload) for d in wire.due(2.0)] == [("uav2", None), ("uav3", None), ("uav4", None)]
    dead = NetworkModel(LinkModel(loss=1.0), vehicles=VEHICLES)
    deliveries, offers, _ = broadcast_rounds(dead, 100, 0.1)
    assert not deliveries and dead.totals("uav1", "uav2")[LOSS] == 25


def test_a_message_reaches_every_other_vehicle_and_never_its_sender():
    model = NetworkModel(LinkModel(latency_mean=0.05), vehicles=("uav1", "uav2"))
    got = model.offer("uav3", 0.0, ORIGIN, 10)  # an unknown sender becomes known
    assert [r for r, _ in got] == ["uav1", "uav2"] and "uav3" in model.vehicles
    assert model.offer("uav1", 1.0, ORIGIN, 10) == [("uav2", 1.05), ("uav3", 1.05)]
    assert all(d.receiver != d.sender for d in advance(model, 10.0))


def test_range_cuts_off_receivers_farther_than_the_limit_from_the_sender():
    model = NetworkModel(LinkModel(range=100.0), vehicles=("uav1", "uav2", "uav3"))
    # Nobody's position is known yet: every receiver is taken to be in range.
    assert len(model.offer("uav1", 0.0, (0.0, 0.0, 100.0), 10)) == 2
    model.offer("uav2", 0.1, (60.0, 80.0, 100.0), 10)  # exactly 100 m from uav1: still in range
    model.offer("uav3", 0.2, (0.0, 0.0, 350.0), 10)  # 250 m above uav1
    assert [r for r, _ in model.offer("uav1", 1.0, (0.0, 0.0, 100.0), 10)] == ["uav2"]
    assert [r for r, _ in model.offer("uav3", 1.1, (0.0, 0.0, 350.0), 10)] == []
    assert model.totals("uav1", "uav3")[RANGE] == 1
    assert model.totals("uav3", "uav2")[RANGE] == 2  # uav2's position was known at uav3's first broadcast
    # The sender's position comes from its broadcast: uav3 closing in is heard again.
    assert [r for r, _ in model.offer("uav3", 2.0, (30.0, 40.0, 100.0), 10)] == ["uav1", "uav2"]
    # A non-finite position is not used; the last good one stays.
    model.offer("uav1", 3.0, (math.nan, 0.0, 0.0), 10)
    assert model.position("uav1") == (0.0, 0.0, 100.0)


def test_partition_groups_cannot_hear_each_other_and_unlisted_vehicles_form_one_more_group():
    groups = parse_groups(" uav1, uav2 | uav3 ")
    assert groups == (frozenset({"uav1", "uav2"}), frozenset({"uav3"}))
    assert not separates(groups, "uav1", "uav2")
    assert separates(groups, "uav1", "uav3")
    assert separates(groups, "uav3", "uav4") and separates(groups, "uav1", "uav4")
    assert not separates(groups, "uav4", "uav5")  # both unlisted: the rest group
    assert parse_groups("") == ()

    model = NetworkModel(LinkModel(), vehicles=VEHICLES)
    model.set_partition(parse_groups("uav1,uav2|uav3"))
    assert [r for r, _ in model.offer("uav1", 0.0, ORIGIN, 10)] == ["uav2"]
    assert [r for r, _ in model.offer("uav4", 0.0, ORIGIN, 10)] == []
    assert model.totals("uav1", "uav3")[PARTITION] == 1 and model.totals("uav4", "uav1")[PARTITION] == 1
    model.set_partition(())
    assert len(model.offer("uav1", 1.0, ORIGIN, 10)) == 3


def test_a_vehicle_with_its_radio_down_neither_sends_nor_receives_until_it_is_back_up():
    model = NetworkModel(LinkModel(), vehicles=VEHICLES)
    model.set_link_down("uav2", True)
    assert model.links_down == {"uav2"}
    assert [r for r, _ in model.offer("uav1", 0.0, ORIGIN, 10)] == ["uav3", "uav4"]  # not to uav2
    assert model.offer("uav2", 0.0, ORIGIN, 10) == []  # nothing from uav2
    assert model.totals("uav1", "uav2")[LINK_DOWN] == 1 and model.totals("uav2", "uav3")[LINK_DOWN] == 1
    stats = {(q.sender, q.receiver): q for q in model.link_stats(0.0)}
    assert stats[("uav2", "uav1")].loss_rate == 1.0 and stats[("uav2", "uav1")].dropped[LINK_DOWN] == 1
    assert stats[("uav1", "uav3")].loss_rate == 0.0
    model.set_link_down("uav2", False)
    assert [r for r, _ in model.offer("uav2", 1.0, ORIGIN, 10)] == ["uav1", "uav3", "uav4"]


def test_scheduled_partitions_hold_from_start_to_end_and_combine():
    schedule = parse_schedule(["10 20 uav1|uav2,uav3", "", "15 inf uav3"])
    assert schedule[0] == PartitionWindow(10.0, 20.0, (frozenset({"uav1"}), frozenset({"uav2", "uav3"})))
    assert schedule[1].end == math.inf
    model = NetworkModel(LinkModel(), vehicles=("uav1", "uav2", "uav3"), schedule=schedule)

    def heard_by(sender: str, t: float) -> list[str]:
        return [r for r, _ in model.offer(sender, t, ORIGIN, 10)]

    assert heard_by("uav1", 9.99) == ["uav2", "uav3"]
    assert heard_by("uav1", 10.0) == []  # start is inclusive
    assert heard_by("uav2", 12.0) == ["uav3"]
    assert heard_by("uav2", 15.0) == []  # both windows: uav3 is cut off as well
    assert heard_by("uav1", 20.0) == ["uav2"]  # end is exclusive; the open-ended window goes on
    assert heard_by("uav3", 1e6) == []


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("uav1||uav2", "empty vehicle id"),
        ("uav1,|uav2", "empty vehicle id"),
        ("uav1,uav2|uav2", "more than once"),
        ("uav1,uav1", "more than once"),
    ],
)
def test_malformed_partitions_are_refused_saying_why(text, expect):
    with pytest.raises(ValueError, match=expect):
        parse_groups(text)


@pytest.mark.parametrize(
    ("entry", "expect"),
    [
        ("10 uav1|uav2", "expected 'START END GROUPS'"),
        ("ten 20 uav1|uav2", "must be numbers"),
        ("20 10 uav1|uav2", "START < END"),
        ("-1 10 uav1|uav2", "0 <= START"),
        ("0 10 uav1||uav2", "empty vehicle id"),
    ],
)
def test_malformed_schedule_entries_are_refused_naming_the_entry(entry, expect):
    with pytest.raises(ValueError, match=expect) as err:
        parse_schedule(["0 1 uav1|uav2", entry])
    assert "entry 1" in str(err.value)


def test_receiver_bandwidth_cap_limits_the_bytes_a_vehicle_receives_and_queues_at_most_queue_limit():
    cap, size, queue = 1000.0, 100, 0.5
    model = NetworkModel(
        LinkModel(bandwidth=cap, queue_limit=queue), vehicles=("uav1", "uav2", "uav3"), stats_window=1e6
    )
    # One message alone takes size / cap to go through.
    assert model.offer("uav1", 0.0, ORIGIN, size) == [("uav2", 0.1), ("uav3", 0.1)]
    advance(model, 1.0)
    # Two senders at 20 Hz each: 4000 bytes/s offered to uav3, which can take 1000.
    t0, duration = 1.0, 20.0
    deliveries = []
    for k in range(int(duration * 20)):
        t = t0 + k * 0.05
        deliveries += advance(model, t)
        model.offer("uav1", t, ORIGIN, size)
        model.offer("uav2", t, ORIGIN, size)
    deliveries += advance(model, 100.0)
    into3 = [d for d in deliveries if d.receiver == "uav3"]
    received = sum(d.size for d in into3)
    assert received / duration == pytest.approx(cap, rel=0.05)
    assert max(d.deliver_at - d.offered_at for d in deliveries) <= queue + size / cap + 1e-9
    drops = model.totals("uav1", "uav3")[BANDWIDTH] + model.totals("uav2", "uav3")[BANDWIDTH]
    assert drops == 2 * 400 - len(into3)
    # uav1 and uav2 each get one sender's 2000 bytes/s through the same 1000 bytes/s cap.
    assert sum(d.size for d in deliveries if d.receiver == "uav1") / duration == pytest.approx(cap, rel=0.05)


def test_link_bandwidth_cap_gives_every_sender_receiver_pair_its_own_channel():
    cap, size = 1000.0, 100
    model = NetworkModel(LinkModel(bandwidth=cap, bandwidth_scope="link"), vehicles=("uav1", "uav2", "uav3"))
    deliveries = []
    for k in range(400):  # 20 s at 20 Hz from each of two senders
        t = k * 0.05
        deliveries += advance(model, t)
        model.offer("uav1", t, ORIGIN, size)
        model.offer("uav2", t, ORIGIN, size)
    deliveries += advance(model, 100.0)
    into3 = sum(d.size for d in deliveries if d.receiver == "uav3") / 20.0
    assert into3 == pytest.approx(2 * cap, rel=0.05)  # two links, each at its cap
    stats = {(s.sender, s.receiver): s for s in model.link_stats(20.0)}
    assert stats[("uav1", "uav3")].bandwidth == pytest.approx(cap, rel=0.05)


def test_the_same_seed_gives_the_same_deliveries_and_another_seed_others():
    link = LinkModel(loss=0.3, latency_mean=0.2, latency_jitter=0.1)

    def run(seed: int, vehicles=VEHICLES) -> list[tuple]:
        model = NetworkModel(link, seed=seed, vehicles=vehicles)
        deliveries, _, _ = broadcast_rounds(model, 300, 0.02)
        return [(d.sender, d.receiver, d.payload, d.deliver_at) for d in deliveries]

    assert run(7) == run(7)
    assert run(7) != run(8)
    # One random stream per link: another vehicle joining leaves the others' links as they were.
    on_link = lambda rows: [r for r in rows if (r[0], r[1]) == ("uav1", "uav2")]  # noqa: E731
    more = run(7, VEHICLES + ("uav9",))
    assert on_link(more) == on_link(run(7)) and any(r[1] == "uav9" for r in more)


def test_link_statistics_are_rates_over_the_window_and_connected_follows_deliveries():
    size = 200
    model = NetworkModel(LinkModel(latency_mean=0.05), vehicles=("uav1", "uav2"), stats_window=5.0)
    for k in range(200):  # uav1 at 10 Hz for 20 s; uav2 is silent
        advance(model, k * 0.1)
        model.offer("uav1", k * 0.1, ORIGIN, size)
    advance(model, 20.0)
    s12, s21 = model.link_stats(20.0)
    assert (s12.sender, s12.receiver) == ("uav1", "uav2")
    assert s12.rate == pytest.approx(10.0, rel=0.03) and s12.bandwidth == pytest.approx(10.0 * size, rel=0.03)
    assert s12.loss_rate == 0.0 and s12.latency_mean == pytest.approx(0.05) and s12.connected
    assert s12.offered == pytest.approx(50, abs=1)  # only the window's
    assert s21.offered == 0 and not s21.connected and math.isnan(s21.loss_rate) and math.isnan(s21.latency_mean)
    later = model.link_stats(21.5)[0]  # 1.5 s of silence > connected_timeout
    assert not later.connected and later.latency_max == pytest.approx(0.05)
    assert model.link_stats(40.0)[0].delivered == 0


def test_a_young_link_reports_its_rate_over_its_own_age():
    model = NetworkModel(LinkModel(), vehicles=("uav1", "uav2"), stats_window=60.0)
    for k in range(11):
        model.offer("uav1", 100.0 + k * 0.1, ORIGIN, 10)
        model.due(100.0 + k * 0.1)
    assert model.link_stats(101.0)[0].rate == pytest.approx(11.0)


def test_link_model_changes_apply_to_new_messages_only():
    model = NetworkModel(LinkModel(latency_mean=1.0), vehicles=("uav1", "uav2"))
    model.offer("uav1", 0.0, ORIGIN, 10)
    model.set_link(LinkModel(latency_mean=0.1))
    model.offer("uav1", 0.5, ORIGIN, 10)
    assert [d.deliver_at for d in advance(model, 5.0)] == [pytest.approx(0.6), pytest.approx(1.0)]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"loss": 1.5}, "loss"),
        ({"latency_mean": -0.1}, "latency_mean"),
        ({"range": math.inf}, "range"),
        ({"bandwidth": math.nan}, "bandwidth"),
        ({"bandwidth_scope": "sender"}, "bandwidth_scope"),
    ],
)
def test_an_invalid_link_model_is_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        NetworkModel(LinkModel(**kwargs))
