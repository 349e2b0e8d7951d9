"""The commander's web console in headless Chromium (Debian's chromium + chromedriver, driven by Selenium).

A pair team (sim_bridge, level-1 and level-2 stacks, mission_planning_agent waiting for the commander)
and commander_console run; the browser submits tests/data/live_view_mission.yaml, reads the proposed plan
in the page and checks it against /team/plan, approves it, sees both vehicles take their tasks and fly
toward them on the page, then aborts (every vehicle holds). Screenshots go to $UAV_CONSOLE_SCREENSHOTS
(default: the test's tmp dir); docs/console/ holds committed copies.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import pytest

from helpers.ros_harness import DATA, wait_until_team_listens

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
PORT = 25201  # this test's port (the issue-15 range 25000-25999)
VEHICLES = ("uav1", "uav2")

pytestmark = pytest.mark.skipif(
    not (os.access(CHROMIUM, os.X_OK) and os.access(CHROMEDRIVER, os.X_OK)),
    reason="needs Debian's chromium and chromium-driver (scripts/setup.sh installs them as root)",
)


@pytest.fixture()
def browser(tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM  # never a downloaded browser
    for a in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1500,1050",
              f"--user-data-dir={tmp_path / 'chromium-profile'}"):  # fmt: skip
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()


def _wait(cond, timeout: float, what: str, interval: float = 0.25):
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        try:
            last = cond()
            if last:
                return last
        except Exception as e:  # a page element being redrawn while read (stale element): try again
            last = e
        time.sleep(interval)
    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what} (last: {last!r})")


def _rows(driver, table: str) -> list[list[str]]:
    """The cells of a table, read in one script (the page redraws every 0.5 s: no element is held)."""
    return driver.execute_script(
        "return Array.from(document.querySelectorAll(arguments[0])).map("
        "r => Array.from(r.querySelectorAll('td')).map(td => td.textContent.trim()))",
        f"[data-testid='{table}'] tbody tr",
    )


def _text(driver, testid: str) -> str:
    return driver.execute_script(
        "const e = document.querySelector(arguments[0]); return e ? e.textContent.trim() : '';",
        f"[data-testid='{testid}']",
    )


def _state(driver, head: str) -> str:
    return driver.execute_script(
        "const e = document.querySelector(arguments[0]); return e ? e.textContent.trim() : '';",
        f"[data-testid='{head}'] [data-testid='state']",
    )


def _positions(driver) -> dict[str, tuple[float, float]]:
    out = {}
    for r in _rows(driver, "vehicles"):
        vid = r[0].split()[0]
        x, y, _z = (float(c) for c in r[1].split(","))
        out[vid] = (x, y)
    return out


def test_submit_read_approve_fly_abort_in_the_browser(launcher, probe, browser, tmp_path):
    from selenium.webdriver.common.by import By

    from uav_team_common import names
    from uav_team_msgs.msg import FaultReport, LinkQualityArray, TeamPerformance, TeamPlan

    shots = Path(os.environ.get("UAV_CONSOLE_SCREENSHOTS", tmp_path / "screens"))
    shots.mkdir(parents=True, exist_ok=True)
    sim_time = ("-p", "use_sim_time:=true")
    team = ",".join(VEHICLES)
    launcher.run("uav_level1_vehicle", "level1_stack", *sim_time, args=("--vehicles", team), name="l1")
    launcher.run("uav_level2_formation", "level2_stack", *sim_time, args=("--vehicles", team), name="l2")
    launcher.run("uav_level3_planning", "mission_planning_agent", *sim_time, "-p", "auto_approve:=false", name="l3")
    launcher.run("uav_level3_planning", "commander_console", *sim_time, "-p", f"port:={PORT}", name="console")
    plans = probe.subscribe(TeamPlan, names.TEAM_PLAN, names.LATCHED_QOS)
    wait_until_team_listens(probe, list(VEHICLES))
    launcher.run("uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={DATA / 'pair.yaml'}", name="sim")

    url = f"http://127.0.0.1:{PORT}/"

    def page_up() -> bool:
        try:
            browser.get(url)
        except Exception:
            return False
        return bool(browser.find_elements(By.CSS_SELECTOR, "[data-testid='submit']"))

    _wait(page_up, 60.0, f"the console at {url}", 1.0)
    _wait(lambda: set(_positions(browser)) >= set(VEHICLES), 60.0, "both vehicles in the page")

    # submit: the page shows the proposal as a table
    mission = str(DATA / "live_view_mission.yaml")
    browser.find_element(By.CSS_SELECTOR, "[data-testid='mission-file']").send_keys(mission)
    browser.find_element(By.CSS_SELECTOR, "[data-testid='submit']").click()
    _wait(lambda: _state(browser, "proposed-head") == "proposed", 30.0, "the proposed plan in the page")
    probe.spin_until(lambda: any(p.state == TeamPlan.STATE_PROPOSED for p in plans), 10.0, "the proposal on /team/plan")
    proposal = next(p for p in reversed(plans) if p.state == TeamPlan.STATE_PROPOSED)
    want = {(a.vehicle_id, t.task_id, t.type) for a in proposal.assignments for t in a.tasks}
    shown = {tuple(r[:3]) for r in _rows(browser, "proposed")}
    assert shown == want, (shown, want)  # the page's table is the plan on /team/plan
    assert {w[1] for w in want} == {"orbit_t1", "watch_p1"}
    head = _text(browser, "proposed-head")
    assert f"{proposal.plan_id} r{proposal.revision}" in head, head
    assert browser.find_elements(By.CSS_SELECTOR, "[data-testid='map'] [data-zone='b1']"), "building b1 not on the map"
    assert browser.find_elements(By.CSS_SELECTOR, "[data-testid='map'] [data-target='t1']"), "target t1 not on the map"
    browser.save_screenshot(str(shots / "console_proposed.png"))

    # approve with a comment: the plan becomes current and executes; the vehicles take their tasks and fly
    browser.find_element(By.CSS_SELECTOR, "[data-testid='comment']").send_keys("go: cleared by the commander")
    browser.find_element(By.CSS_SELECTOR, "[data-testid='approve']").click()
    _wait(lambda: _state(browser, "current-head") == "executing", 30.0, "the current plan executing")
    assert _state(browser, "proposed-head") == "", "the approved proposal is still shown as proposed"
    watcher = next(a.vehicle_id for a in proposal.assignments for t in a.tasks if t.task_id == "watch_p1")
    point = next(t.point for a in proposal.assignments for t in a.tasks if t.task_id == "watch_p1")
    start = _positions(browser)[watcher]
    d0 = math.hypot(start[0] - point.x, start[1] - point.y)

    def flying() -> bool:
        rows = {r[0].split()[0]: r for r in _rows(browser, "vehicles")}
        active = all(rows[v][4] == "active" for v in VEHICLES)
        x, y = _positions(browser)[watcher]
        return active and math.hypot(x - point.x, y - point.y) < d0 - 60.0

    _wait(flying, 60.0, f"both tasks active and {watcher} 60 m closer to watch_p1 in the page")
    timeline = _text(browser, "timeline")
    assert "approved" in timeline and "go: cleared by the commander" in timeline, timeline
    assert browser.find_elements(By.CSS_SELECTOR, f"[data-testid='map'] [data-route^='{watcher}/watch_p1']")
    # faults, QoS alerts and advice as they come: published here as FDI, QoS assessment and performance would
    fault = FaultReport(vehicle_id="uav1", fault=FaultReport.FAULT_GPS_BIAS, severity=FaultReport.SEVERITY_WARNING,
                        active=True, description="position residual 35 m over 20 m")  # fmt: skip
    probe.node.create_publisher(FaultReport, names.vehicle_topic("uav1", names.FDI_FAULTS), names.EVENT_QOS).publish(
        fault
    )
    qos_pub = probe.node.create_publisher(LinkQualityArray, names.TEAM_QOS, names.COMMAND_QOS)
    perf_pub = probe.node.create_publisher(TeamPerformance, names.TEAM_PERFORMANCE, names.COMMAND_QOS)

    def alerts_shown() -> bool:
        qos_pub.publish(LinkQualityArray(alerts=["link uav1-uav2: loss 45 % > 30 %"]))
        perf_pub.publish(TeamPerformance(recommendations=["replan: coverage stalled"]))
        probe.spin_for(0.3)
        text = _text(browser, "alerts")
        return "gps_bias" in text and "loss 45 %" in text and "coverage stalled" in text

    _wait(alerts_shown, 30.0, "the fault, the QoS alert and the advice in the page")
    timeline = _text(browser, "timeline")
    assert "FAULT uav1: gps_bias" in timeline and "QoS alert: link uav1-uav2" in timeline, timeline
    browser.save_screenshot(str(shots / "console_flying.png"))

    # abort: execution stops, every vehicle holds
    browser.find_element(By.CSS_SELECTOR, "[data-testid='abort']").click()
    browser.switch_to.alert.accept()
    _wait(lambda: _state(browser, "current-head") == "aborted", 30.0, "the plan aborted in the page")
    probe.spin_until(lambda: plans[-1].state == TeamPlan.STATE_ABORTED, 10.0, "ABORTED on /team/plan")
    _wait(lambda: "hold" in _text(browser, "timeline"), 10.0, "the abort on the timeline")
    browser.save_screenshot(str(shots / "console_aborted.png"))
    for f in ("console_proposed.png", "console_flying.png", "console_aborted.png"):
        assert (shots / f).stat().st_size > 10_000, f
