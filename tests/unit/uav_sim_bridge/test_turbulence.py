"""Turbulence (issue 3, deliverable 3): the Dryden gust generator and its effect on every model.

The generator (`models.turbulence`) is checked against the MIL-F-8785C low-altitude
model it implements: intensities and scale lengths, the sample standard deviation
over long runs and the correlation time L / V, at a coarse and at the physics
step (the discretisation is exact, so both must agree). Then in the simulator:
a JSBSim zagi_mav's gust properties carry the gusts (zero without turbulence) and
its baseline autopilot still holds altitude; the kinematic unicycle and point
mass show them in their ground velocity; the scenario and `set_wind` refuse bad
intensities. Also pinned: why JSBSim's own turbulence is not used (it takes the
height above sea level).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_sim_bridge.models import setpoint_modes as sm
from uav_sim_bridge.models.jsbsim_aircraft import FixedWingVehicle, JSBSimAircraft
from uav_sim_bridge.models.turbulence import FT, DrydenGusts, body_to_enu, dryden_params
from uav_sim_bridge.scenario import ConfigError, GeodeticOrigin, Scenario, VehicleSpec, load_scenario
from uav_sim_bridge.sim_core import TeamSimulator

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
PHYSICS_RATE = 120.0


def sample(gen: DrydenGusts, n: int, dt: float, airspeed: float, height: float) -> np.ndarray:
    """n body-frame gusts (u, v, w) at a constant airspeed and height (yaw 0)."""
    out = np.empty((n, 3))
    for k in range(n):
        gen.step(airspeed, height, 0.0, dt)
        out[k] = gen.gust_body
    return out


def autocorrelation(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


# -- the generator -------------------------------------------------------------------
def test_dryden_parameters_are_the_mil_f_8785c_low_altitude_ones():
    h_ft = 100.0 / FT
    p = dryden_params(1.0, 100.0)
    assert p.sigma_w == 1.0 and p.length_w == pytest.approx(100.0)
    assert p.sigma_u == p.sigma_v == pytest.approx(1.0 / (0.177 + 0.000823 * h_ft) ** 0.4)
    assert p.length_u == p.length_v == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * FT)
    assert p.sigma_u == pytest.approx(1.38, abs=0.01) and p.length_u == pytest.approx(262.8, abs=0.5)
    # h is clamped to [10, 1000] ft: at 1000 ft the three are equal (isotropic), below 10 ft frozen
    top = dryden_params(1.0, 2000.0)
    assert top.sigma_u == pytest.approx(1.0) and top.length_u == pytest.approx(1000.0 * FT)
    assert dryden_params(1.0, 0.0) == dryden_params(1.0, 10.0 * FT)


@pytest.mark.parametrize("dt", [0.1, 1.0 / PHYSICS_RATE])
def test_gust_standard_deviation_is_within_ten_percent_of_sigma(dt):
    v, h, sigma_w = 20.0, 50.0, 1.0
    p = dryden_params(sigma_w, h)
    duration = 10000.0 if dt > 0.05 else 1000.0  # s: >= 100 correlation times of u (coarse step), 400 of w
    g = sample(DrydenGusts(3, "uav1", sigma_w), int(duration / dt), dt, v, h)
    std = g.std(axis=0)
    print(f"dt {dt:.4f} s: std u v w {np.round(std, 3)} m/s, expected {p.sigma_u:.3f} {p.sigma_v:.3f} {p.sigma_w:.3f}")
    axes = (0, 1, 2) if dt > 0.05 else (2,)  # the physics step's run is long enough for w only (T_w = 2.5 s)
    for i in axes:
        expected = (p.sigma_u, p.sigma_v, p.sigma_w)[i]
        assert abs(std[i] / expected - 1.0) < 0.10, (i, std, expected)
        assert abs(g[:, i].mean()) < 0.1 * expected, (i, g.mean(axis=0))


def test_correlation_time_is_the_scale_length_over_the_airspeed():
    """Dryden: rho_u(tau) = exp(-tau V / L_u); rho_w(tau) = exp(-tau V / L_w) (1 - tau V / (2 L_w))."""
    dt, h = 0.25, 50.0  # the step is exact: a coarse one samples the same process
    p = dryden_params(1.0, h)
    measured, runs = {}, {}
    for v in (10.0, 20.0):
        g = runs[v] = sample(DrydenGusts(11, "uav1", 1.0), int(20000.0 / dt), dt, v, h)
        t_u, t_w = p.length_u / v, p.length_w / v
        rho_u = autocorrelation(g[:, 0], round(t_u / dt))
        rho_w = autocorrelation(g[:, 2], round(t_w / dt))
        rho_w_half = autocorrelation(g[:, 2], round(0.5 * t_w / dt))
        measured[v] = (t_u, t_w, rho_u, rho_w, rho_w_half)
        assert rho_u == pytest.approx(math.exp(-1.0), abs=0.06), measured
        assert rho_w == pytest.approx(0.5 * math.exp(-1.0), abs=0.05), measured
        assert rho_w_half == pytest.approx(0.75 * math.exp(-0.5), abs=0.05), measured
    print("V: (T_u, T_w, rho_u(T_u), rho_w(T_w), rho_w(T_w/2))", {v: np.round(m, 3) for v, m in measured.items()})
    # twice the speed, half the correlation time: at the slow T_u the fast gusts have decorrelated further
    assert autocorrelation(runs[20.0][:, 0], round(p.length_u / 10.0 / dt)) == pytest.approx(math.exp(-2.0), abs=0.06)


def test_same_seed_and_id_give_the_same_gusts_another_seed_or_id_other_gusts():
    def run(seed, vid):
        return sample(DrydenGusts(seed, vid, 1.5), 600, 1.0 / PHYSICS_RATE, 15.0, 80.0)

    a = run(5, "uav1")
    assert np.array_equal(a, run(5, "uav1"))
    assert not np.array_equal(a, run(6, "uav1")) and not np.array_equal(a, run(5, "uav2"))
    assert np.abs(a - run(6, "uav1")).max() > 0.5


def test_zero_intensity_gives_no_gust_and_draws_nothing():
    g = DrydenGusts(1, "uav1", 0.0)
    assert np.array_equal(g.step(15.0, 100.0, 0.3, 0.01), np.zeros(3))
    ref = DrydenGusts(1, "uav1", 0.8)
    g.set_intensity(0.8)  # nothing was drawn while off: the same stream as one started at 0.8
    assert np.array_equal(sample(g, 50, 0.01, 15.0, 100.0), sample(ref, 50, 0.01, 15.0, 100.0))


def test_body_gust_is_rotated_to_enu_by_the_heading():
    # heading north (ENU yaw pi/2): u gust points north, v (starboard) east, w (down) is -z
    assert body_to_enu(np.array([1.0, 2.0, 3.0]), math.pi / 2) == pytest.approx([2.0, 1.0, -3.0])
    assert body_to_enu(np.array([1.0, 2.0, 3.0]), 0.0) == pytest.approx([1.0, -2.0, -3.0])


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, 5.5, "strong"])
def test_bad_intensities_are_refused_with_the_definition(bad):
    with pytest.raises(ValueError, match=r"sigma_w.*\[0, 5\] m/s"):
        DrydenGusts(0, "uav1", bad)


# -- in the simulator ----------------------------------------------------------------
def single(model: str, position, yaw: float, airspeed: float, turbulence: float, wind=(0.0, 0.0, 0.0)) -> TeamSimulator:
    spec = VehicleSpec("v", model, position, yaw, airspeed)
    return TeamSimulator(Scenario("t", "<t>", ORIGIN, 4, 0.0, (spec,), (), wind, turbulence=turbulence), PHYSICS_RATE)


def fly_zagi(turbulence: float, duration: float):
    """A zagi_mav holding heading east, 100 m, 15 m/s in a 3 m/s north wind; per step: gust props, total - steady wind."""
    sim = single("zagi_mav", (0.0, 0.0, 100.0), 0.0, 15.0, turbulence, wind=(0.0, 3.0, 0.0))
    sim.set_setpoint("v", sm.Setpoint(sm.MODE_HEADING_ALT_SPEED, yaw=0.0, altitude=100.0, airspeed=15.0))
    fdm = sim.vehicles["v"].aircraft.fdm
    names = ("north", "east", "down")
    gust, excess, z, airspeed = [], [], [], []
    while sim.t < duration - 1e-9:
        sim.step()
        gust.append([fdm[f"atmosphere/gust-{n}-fps"] for n in names])
        excess.append([fdm[f"atmosphere/total-wind-{n}-fps"] - fdm[f"atmosphere/wind-{n}-fps"] for n in names])
        s = sim.states()["v"]
        z.append(s.position[2])
        airspeed.append(s.airspeed)
    return sim, np.array(gust) * FT, np.array(excess) * FT, np.array(z), np.array(airspeed)


def test_zagi_mav_in_turbulence_feels_the_gusts_and_still_holds_altitude():
    """sigma_w = 1 m/s ("light-to-moderate") for 300 s at 100 m: sigma_u = 1.38 m/s, L_w = 100 m (T_w = 6.7 s).

    The altitude bound: measured max |z - 100| = 2.5 m over the 280 s after the first 20 s (3.0 m, std
    0.9 m, without the steady wind; 6.7 m at the "severe" sigma_w = 2.3 m/s); 10 m is four times that,
    and what a 100 m cruise over recon5's 30-45 m roofs can afford.
    """
    sim, gust, excess, z, airspeed = fly_zagi(1.0, 300.0)
    assert sim.vehicles["v"].aircraft.wind() == pytest.approx([0.0, 3.0, 0.0])  # the steady wind is untouched
    # JSBSim applies exactly the gust written before the step (total wind = steady + gust)
    assert np.abs(excess - gust).max() < 1e-9
    std = gust.std(axis=0)
    settle = int(20.0 * PHYSICS_RATE)
    dz = np.abs(z[settle:] - 100.0)
    print(f"gust std N E D {np.round(std, 2)} m/s; |z - 100| max {dz.max():.2f} m, airspeed std {airspeed.std():.2f}")
    assert 0.7 < std[2] < 1.3  # vertical: sigma_w = 1 m/s (45 correlation times: +-30 % is > 4 sampling sigmas)
    assert np.all((0.5 < std[:2]) & (std[:2] < 2.0))  # horizontal: sigma_u = 1.38 m/s with T_u = 17.5 s
    assert airspeed[settle:].std() > 0.2  # the aircraft feels it (in still air the std is 3e-7 m/s)
    assert dz.max() < 10.0


def test_zagi_mav_without_turbulence_has_no_gust():
    _, gust, excess, z, airspeed = fly_zagi(0.0, 30.0)
    assert not gust.any() and not excess.any()
    assert airspeed[-int(10 * PHYSICS_RATE) :].std() < 1e-3


def test_jsbsim_own_milspec_turbulence_depends_on_the_height_above_sea_level():
    """Why `models.turbulence` feeds JSBSim's gust properties instead of ``atmosphere/turb-type`` 3.

    Same W20 (10 m/s, i.e. sigma_w = 1 m/s in the low-altitude model), same height above ground
    (100 m), terrain at sea level vs at the scenarios' 488 m: JSBSim 1.3 takes the height above sea
    level, so at 488 m (1930 ft) it mostly uses the high-altitude table of the severity index.
    Measured: vertical std 0.96 vs 4.4 m/s at severity 6. If this ever fails, JSBSim changed and
    its own model could be reconsidered.
    """
    out = {}
    for h0 in (0.0, 488.0):
        ac = JSBSimAircraft(origin=(ORIGIN.lat, ORIGIN.lon, h0), z=100.0, airspeed=15.0)
        f = ac.fdm
        f["simulation/randomseed"] = 1
        f["atmosphere/turb-type"] = 3
        f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = 10.0 / FT
        f["atmosphere/turbulence/milspec/severity"] = 6
        v = FixedWingVehicle(ac)
        down = []
        for _ in range(int(60 * PHYSICS_RATE)):
            v.step()
            down.append(f["atmosphere/turb-down-fps"] * FT)
        out[h0] = float(np.std(down))
    print("JSBSim milspec vertical gust std by terrain height:", out)
    assert out[0.0] == pytest.approx(1.0, rel=0.25)
    assert out[488.0] > 2.5 * out[0.0]


def test_unicycle_ground_velocity_carries_the_gusts():
    sim = single("unicycle", (0.0, 0.0, 80.0), 0.0, 15.0, 1.0, wind=(2.0, 0.0, 0.0))
    sim.set_setpoint("v", sm.Setpoint(sm.MODE_HEADING_ALT_SPEED, yaw=0.0, altitude=80.0, airspeed=15.0))
    gen = sim.gusts["v"]
    dev, gusts = [], []
    for _ in range(int(60 * PHYSICS_RATE)):
        sim.step()
        s = sim.states()["v"]
        dev.append(s.velocity[:2] - (s.airspeed * np.array([math.cos(s.rpy[2]), math.sin(s.rpy[2])]) + (2.0, 0.0)))
        gusts.append(body_to_enu(gen.gust_body, s.rpy[2])[:2])
    dev, gusts = np.array(dev), np.array(gusts)
    print(f"unicycle ground velocity - (air velocity + steady wind): std E N {np.round(dev.std(axis=0), 2)} m/s")
    assert np.abs(dev - gusts).max() < 0.05  # what it drifts with is the gust (heading moves slightly in a step)
    assert np.all(dev.std(axis=0) > 0.5)
    calm = single("unicycle", (0.0, 0.0, 80.0), 0.0, 15.0, 0.0, wind=(2.0, 0.0, 0.0))
    for _ in range(int(10 * PHYSICS_RATE)):
        calm.step()
    assert calm.states()["v"].velocity[:2] == pytest.approx([17.0, 0.0])


def test_point_mass_ground_velocity_shows_the_gusts_through_its_drag():
    def fly(turbulence: float) -> np.ndarray:
        sim = single("point_mass", (0.0, 0.0, 50.0), 0.0, 0.0, turbulence)
        sim.set_setpoint("v", sm.Setpoint(sm.MODE_VELOCITY, velocity=(10.0, 0.0, 0.0)))
        vel = []
        for _ in range(int(60 * PHYSICS_RATE)):
            sim.step()
            vel.append(sim.states()["v"].velocity)
        return np.array(vel[int(15 * PHYSICS_RATE) :])  # after the acceleration to 10 m/s

    calm, rough = fly(0.0).std(axis=0), fly(1.0).std(axis=0)
    print(f"point mass at 10 m/s: ground velocity std E N U calm {np.round(calm, 4)}, sigma_w 1: {np.round(rough, 3)}")
    assert np.all(calm < 1e-3) and np.all(rough > 0.05)


def test_chain4_has_no_turbulence_generator():
    sim = single("chain4", (0.0, 0.0, 10.0), 0.0, 0.0, 2.0)
    assert "v" not in sim.gusts


def test_set_wind_sets_and_stops_turbulence_and_refuses_bad_values_changing_nothing():
    sim = single("unicycle", (0.0, 0.0, 80.0), 0.0, 15.0, 0.0)
    sim.set_wind((1.0, 0.0, 0.0), turbulence=1.2)
    assert sim.turbulence == 1.2 and sim.gusts["v"].sigma_w == 1.2
    sim.step()
    sim.step()
    assert sim.vehicles["v"]._gust.any()
    sim.set_wind((1.0, 0.0, 0.0))  # no turbulence argument: kept (backward compatible call)
    assert sim.turbulence == 1.2
    for bad in (-0.5, math.nan, 50.0):
        with pytest.raises(ValueError, match="sigma_w"):
            sim.set_wind((3.0, 3.0, 0.0), turbulence=bad)
        assert sim.turbulence == 1.2 and list(sim.wind) == [1.0, 0.0, 0.0]
    sim.set_wind((1.0, 0.0, 0.0), turbulence=0.0)
    sim.step()
    assert not sim.vehicles["v"]._gust.any()  # zeroed at the first step without turbulence
    sim.step()
    assert sim.states()["v"].velocity[:2] == pytest.approx([16.0, 0.0])


SCENARIO = """
name: turbulent
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
wind: [3.0, 0.0, 0.0]
turbulence: TURB
vehicles:
  - {id: uav1, model: unicycle, position: [0.0, 0.0, 80.0], yaw: 0.0, airspeed: 15.0}
"""


def test_scenario_turbulence_is_read_and_defaults_to_none(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text(SCENARIO.replace("TURB", "0.8"))
    sc = load_scenario(f)
    assert sc.turbulence == 0.8 and TeamSimulator(sc).gusts["uav1"].sigma_w == 0.8
    f.write_text(SCENARIO.replace("turbulence: TURB\n", ""))
    assert load_scenario(f).turbulence == 0.0


@pytest.mark.parametrize("value", ["-1", ".nan", "20.0", "strong"])
def test_scenario_with_a_bad_turbulence_is_rejected_naming_file_and_key(tmp_path, value):
    f = tmp_path / "bad_turb.yaml"
    f.write_text(SCENARIO.replace("TURB", value))
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    msg = str(e.value)
    print(msg)
    assert "bad_turb.yaml" in msg and "turbulence" in msg
