"""mavlink_bridge link URLs and link lists: what is accepted, and what is refused with which reason."""

from __future__ import annotations

import re

import pytest

from uav_sim_bridge.mavlink_link import (
    LinkSpec,
    LinkUrl,
    LinkUrlError,
    check_links,
    links_from_reader,
    parse_link_list,
    parse_link_spec,
    parse_link_url,
)
from uav_team_common.config_reader import ConfigError, load_yaml


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("udp://:14550", LinkUrl("udpin", "0.0.0.0", 14550)),
        ("udp://127.0.0.1:14550", LinkUrl("udpin", "127.0.0.1", 14550)),
        ("udpin://0.0.0.0:14551", LinkUrl("udpin", "0.0.0.0", 14551)),
        ("udpout://127.0.0.1:14580", LinkUrl("udpout", "127.0.0.1", 14580)),
        ("udpout:localhost:14580", LinkUrl("udpout", "localhost", 14580)),  # mavutil spelling
        ("UDPOUT://gcs-1.local:9000", LinkUrl("udpout", "gcs-1.local", 9000)),
        ("tcp://127.0.0.1:5760", LinkUrl("tcp", "127.0.0.1", 5760)),
        ("  tcp://10.0.0.2:5762 ", LinkUrl("tcp", "10.0.0.2", 5762)),
        ("/dev/ttyUSB0:57600", LinkUrl("serial", device="/dev/ttyUSB0", baud=57600)),
        (
            "/dev/serial/by-id/usb-ArduPilot_Pixhawk1-if00:115200",
            LinkUrl("serial", device="/dev/serial/by-id/usb-ArduPilot_Pixhawk1-if00", baud=115200),
        ),
        ("serial:///dev/ttyACM0:921600", LinkUrl("serial", device="/dev/ttyACM0", baud=921600)),
    ],
)
def test_link_urls_parse_to_scheme_host_port_or_device_baud(text, expected):
    url = parse_link_url(text)
    assert url == expected
    assert parse_link_url(str(url)) == url  # the canonical form parses back to itself


def test_udp_without_direction_listens_like_mavutil_and_mavros():
    assert parse_link_url("udp://:14550").scheme == "udpin"
    assert parse_link_url("udp://:14550").datagram and not parse_link_url("tcp://h:1").datagram


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "empty link URL"),
        ("udpx://1.2.3.4:5", "unknown scheme 'udpx'"),
        ("http://example.com:80", "unknown scheme 'http'"),
        ("udpout://127.0.0.1", "missing ':port'"),
        ("udpout://:14550", "udpout needs a host"),
        ("tcp://:5760", "tcp needs a host"),
        ("udpin://:0", "port 0 is not in 1..65535"),
        ("udpin://:70000", "port 70000 is not in 1..65535"),
        ("tcp://host:http", "port 'http' is not a number"),
        ("udp://0.0.0.0:14550@127.0.0.1:14555", "nothing more"),
        ("tcp://[::1]:5760", "IPv6 addresses are not supported"),
        ("tcp://bad_host!:5760", "is not a host name or IPv4 address"),
        ("/dev/ttyUSB0", "needs a baud rate"),
        ("/dev/ttyUSB0:57601", "baud rate 57601 is not one of"),
        ("/dev/ttyUSB0:fast", "baud rate 'fast' is not a number"),
        ("serial:ttyUSB0:57600", "absolute path"),
        ("14550", "not a link URL"),
    ],
)
def test_bad_link_urls_are_refused_with_the_reason(text, reason):
    with pytest.raises(LinkUrlError, match=re.escape(reason)):
        parse_link_url(text)


def test_link_spec_is_id_equals_url_with_a_signing_link_id_per_entry():
    spec = parse_link_spec("uav1=udpout://127.0.0.1:14550", 4)
    assert spec == LinkSpec("uav1", LinkUrl("udpout", "127.0.0.1", 14550), 0, 5)
    with pytest.raises(LinkUrlError, match=r"expected <vehicle id>=<url>"):
        parse_link_spec("udpout://127.0.0.1:14550")
    with pytest.raises(LinkUrlError, match=r"'uav-1' is not a vehicle id"):
        parse_link_spec("uav-1=udpout://127.0.0.1:14550")
    with pytest.raises(LinkUrlError, match=r"links\[3\]: 'udpout://x': missing"):
        parse_link_spec("uav1=udpout://x", 3)


def test_link_list_skips_empty_entries_and_refuses_duplicates_unknown_ids_and_shared_ports():
    specs = parse_link_list(["", "uav1=udp://:14550", "uav2=tcp://127.0.0.1:5760"])
    assert [s.vehicle_id for s in specs] == ["uav1", "uav2"]
    with pytest.raises(LinkUrlError, match="'uav1' has two links"):
        parse_link_list(["uav1=udp://:14550", "uav1=udp://:14551"])
    with pytest.raises(LinkUrlError, match=r"unknown vehicle id 'uav3' \(parameter 'vehicles' is \['uav1', 'uav2'\]\)"):
        parse_link_list(["uav3=udp://:14550"], ["uav1", "uav2"])
    with pytest.raises(LinkUrlError, match="uav2 and uav1 both use udpin://127.0.0.1:14550"):
        parse_link_list(["uav1=udp://:14550", "uav2=udpin://127.0.0.1:14550"])
    with pytest.raises(LinkUrlError, match="both use /dev/ttyUSB0:57600"):
        parse_link_list(["uav1=/dev/ttyUSB0:57600", "uav2=/dev/ttyUSB0:57600"])
    # two clients of one address are fine (one autopilot per system id would need system_id)
    assert len(parse_link_list(["uav1=udpout://127.0.0.1:14550", "uav2=udpout://127.0.0.1:14560"])) == 2
    check_links([LinkSpec("a", LinkUrl("tcp", "h", 1))], known_ids=[""])  # an empty 'vehicles' means no check


def test_links_file_accepts_short_and_long_entries_and_names_the_key_of_an_error(tmp_path):
    f = tmp_path / "links.yaml"
    f.write_text(
        "links:\n"
        "  - uav1=udpin://0.0.0.0:14550\n"
        "  - {id: uav2, url: 'tcp://127.0.0.1:5770', system_id: 2, link_id: 9}\n"
    )
    specs = links_from_reader(load_yaml(f))
    assert specs[0] == LinkSpec("uav1", LinkUrl("udpin", "0.0.0.0", 14550), 0, 1)
    assert specs[1] == LinkSpec("uav2", LinkUrl("tcp", "127.0.0.1", 5770), 2, 9)

    f.write_text("links:\n  - {id: uav2, url: 'tcp://127.0.0.1'}\n")
    with pytest.raises(ConfigError, match=r"links\[0\]\.url: 'tcp://127.0.0.1': missing ':port'"):
        links_from_reader(load_yaml(f))
    f.write_text("links:\n  - {id: uav2, url: 'tcp://h:1', sysid: 2}\n")
    with pytest.raises(ConfigError, match=r"links\[0\]\.sysid: unknown key"):
        links_from_reader(load_yaml(f))
    f.write_text("links: []\nextra: 1\n")
    with pytest.raises(ConfigError, match=r"extra: unknown key"):
        links_from_reader(load_yaml(f))
    f.write_text("links:\n  - uav1=udp://:14550\n  - uav1=udp://:14551\n")
    with pytest.raises(LinkUrlError, match=r"links.yaml: links: vehicle 'uav1' has two links"):
        links_from_reader(load_yaml(f))
