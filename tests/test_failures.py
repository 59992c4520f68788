"""The failure model (issue "Landing-gear failures"): each test compares a failed run with the
same run unfailed, and expects what the physics says, not a tuned number."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import SCENARIOS, at, simulate

from sim_core.config import ConfigError
from sim_core.failures import FailureSpec
from sim_core.params import load_aircraft
from sim_core.scenario import load_scenario, parse_set_args
from sim_core.simulation import Simulation

AC = load_aircraft("bizjet")


def scen(failures=(), duration=12.0, throttle=0.0, **kw):
    d = {"aircraft": "bizjet", "duration_s": duration,
         "controls": {"throttle": throttle, "flaps": "up", **kw.pop("controls", {})}, **kw}
    if failures:
        d["failures"] = list(failures)
    return d


def f(strut, kind, sev=None, at_s=2.0, trigger="at_time", **extra):
    d = {"strut": strut, "kind": kind, "trigger": trigger, **extra}
    if at_s is not None and trigger in ("at_time", "after_contact"):
        d["at_s"] = at_s
    if sev is not None:
        d["severity"] = sev
    return d


@pytest.fixture(scope="module")
def rest():
    return simulate(scen(), record_every=10)


@pytest.fixture(scope="module")
def roll():
    return simulate(scen(throttle=0.5), record_every=10)


def end(tel, name):
    return float(tel[name][-1])


def test_nose_spring_degradation_lowers_the_nose(rest):
    _s0, t0 = rest
    _s, t = simulate(scen([f("nose", "oleo_spring", 0.5)]), record_every=10)
    assert end(t, "nose_hub_dist_m") < end(t0, "nose_hub_dist_m") - 0.02
    assert end(t, "theta_deg") < end(t0, "theta_deg") - 0.2
    for m in ("left", "right"):
        assert end(t, f"{m}_tire_force_N") == pytest.approx(end(t0, f"{m}_tire_force_N"), rel=0.02)


def test_main_spring_degradation_lowers_and_rolls_toward_it(rest):
    _s0, t0 = rest
    _s, t = simulate(scen([f("left", "oleo_spring", 0.5)]), record_every=10)
    assert end(t, "h_cg_m") < end(t0, "h_cg_m") - 0.005
    assert end(t, "phi_deg") < -0.3      # left wing down
    assert end(t, "left_hub_dist_m") < end(t0, "left_hub_dist_m") - 0.02


def test_damper_degradation_same_steady_state_slower_decay(rest):
    _s0, t0 = rest
    _s, t = simulate(scen([f("left", "oleo_damper", 0.3, trigger="init")]), record_every=10)
    for col in ("theta_deg", "h_cg_m", "left_tire_force_N", "nose_tire_force_N"):
        assert end(t, col) == pytest.approx(end(t0, col), rel=0.01)
    # the release oscillation lasts longer: more motion left between 2 and 5 s
    win = (t["t_s"] > 2.0) & (t["t_s"] < 5.0)
    assert np.std(t["left_tire_force_N"][win]) > 1.5 * np.std(t0["left_tire_force_N"][win])


def test_oleo_jam_freezes_the_hub_distance(roll):
    s, t = simulate(scen([f("nose", "oleo_jam")], throttle=0.5), record_every=1)
    after = t["t_s"] >= 2.0
    L = t["nose_hub_dist_m"][after]
    assert np.max(np.abs(L - L[0])) < 1e-3
    before = t["nose_hub_dist_m"][(t["t_s"] > 0.5) & (t["t_s"] < 2.0)]
    assert np.ptp(before) > 5e-3           # it was moving before
    ev = [e for e in s.events if e["type"] == "failure"]
    assert ev and ev[0]["t_s"] == pytest.approx(2.0) and ev[0]["trigger"] == "at_time"
    assert t["nose_failed"][after].min() == 1.0 and t["nose_failed"][~after].max() == 0.0


def test_tire_degradation_lowers_that_corner(rest):
    _s0, t0 = rest
    _s, t = simulate(scen([f("left", "tire_degradation", 0.3)]), record_every=10)
    assert end(t, "left_hub_height_m") < end(t0, "left_hub_height_m") - 0.03
    assert end(t, "phi_deg") < -0.2


def test_tire_loss_drops_onto_the_rim_and_drags(rest, roll):
    sp = AC.strut("nose")
    _s0, t0 = rest
    _s, t = simulate(scen([f("nose", "tire_loss")]), record_every=10)
    drop = end(t0, "nose_hub_height_m") - end(t, "nose_hub_height_m")
    # on the tire the hub sits R_tire - F/k2 up; on the rim R_rim - F/k_rim
    load = end(t0, "nose_tire_force_N")
    expected = (sp.tire_radius_m - load / sp.k_tire_N_per_m) - (sp.rim_radius_m - load / sp.k_rim_N_per_m)
    assert drop == pytest.approx(expected, rel=0.15)
    assert drop == pytest.approx(sp.tire_radius_m - sp.rim_radius_m, rel=0.3)
    # moving: the rim's rolling resistance makes the aircraft accelerate less at the same thrust
    _r0, tr0 = roll
    _r, tr = simulate(scen([f("nose", "tire_loss")], throttle=0.5), record_every=10)
    assert end(tr, "gs_mps") < end(tr0, "gs_mps") - 0.5


def test_nose_blowout_turning_spike(roll):
    s, t = simulate(scen([f("nose", "tire_blowout", 0.3)], throttle=0.5), record_every=1)
    i = int(np.argmin(np.abs(t["t_s"] - 2.0)))
    assert t["nose_turn_angle_rad"][i] == pytest.approx(0.3, rel=1e-6)
    assert np.max(np.abs(t["nose_turn_angle_rad"][:i])) < 1e-9
    assert abs(t["nose_turn_angle_rad"][i + 1000]) < 0.01   # a spike, gone a second later
    # the spike (to the right, positive) and the side kick (along +y_T) yaw the aircraft right;
    # the unfailed roll stays straight
    assert end(t, "psi_deg") > 0.2 and abs(end(roll[1], "psi_deg")) < 1e-6


def test_shimmy_amplitude_and_frequency():
    amp, freq = 0.05, 10.0
    _s, t = simulate(scen([f("nose", "shimmy", amp, frequency_hz=freq)], throttle=0.5), record_every=1)
    sel = t["t_s"] >= 3.0
    ts, psi = t["t_s"][sel], t["nose_turn_angle_rad"][sel]
    assert (psi.max() - psi.min()) / 2.0 == pytest.approx(amp, rel=0.01)
    up = ts[1:][(psi[1:] > 0) & (psi[:-1] <= 0)]
    assert 1.0 / np.mean(np.diff(up)) == pytest.approx(freq, rel=0.01)


def _yaw(t):
    return end(t, "psi_deg")


def test_brake_degradation_yaws_toward_the_other_side():
    base = scen(duration=8.0, initial={"forward_speed_mps": 20.0}, controls={"brake_left": 0.5, "brake_right": 0.5})
    _s0, t0 = simulate(base, record_every=10)
    _s, t = simulate({**base, "failures": [f("left", "brake_degradation", 0.3)]}, record_every=10)
    assert abs(_yaw(t0)) < 0.01
    assert _yaw(t) > 1.0                # heading increases: the nose goes right


def test_brake_jam_yaws_toward_the_jammed_side():
    base = scen(duration=8.0, initial={"forward_speed_mps": 20.0})
    _s0, t0 = simulate(base, record_every=10)
    _s, t = simulate({**base, "failures": [f("right", "brake_jam", 0.5)]}, record_every=10)
    assert abs(_yaw(t0)) < 0.01
    assert _yaw(t) > 1.0
    _s, t = simulate({**base, "failures": [f("left", "brake_jam", 0.5)]}, record_every=10)
    assert _yaw(t) < -1.0


@pytest.mark.parametrize("kind, strut", [("not_deployed", "nose"), ("severed", "nose"),
                                          ("not_deployed", "left"), ("severed", "right")])
def test_missing_strut_settles_on_structure(kind, strut):
    trig = "init" if kind == "not_deployed" else "at_time"
    s, t = simulate(scen([f(strut, kind, trigger=trig)], duration=10.0), record_every=10)
    contacts = [e["point"] for e in s.events if e["type"] == "structure_contact"]
    assert contacts, "no structure contact event"
    assert end(t, "structure_contacts") >= 1
    assert abs(end(t, "w_mps")) < 0.01 and abs(end(t, "q_degps")) < 0.05   # at rest on it
    assert end(t, f"{strut}_tire_force_N") == 0.0 and end(t, f"{strut}_oleo_force_N") == 0.0
    if strut == "nose":
        assert any(p.startswith(("nose", "belly")) for p in contacts)
        assert end(t, "theta_deg") < -2.0
    else:
        side = "left" if strut == "left" else "right"
        assert any(side in p for p in contacts)


def _hard_landing(**thr):
    return scen(duration=3.0, initial={"wheel_height_m": 0.3, "euler_deg": [-1.5, 4.0, 0.0],
                                       "forward_speed_mps": 60.0, "sink_rate_mps": 2.5},
                controls={"flaps": "landing"}, thresholds=thr)


@pytest.mark.parametrize("which, label, column, kind", [
    ("tire_burst_N", "tire_burst_N", "tire_force_N", "tire_blowout"),
    ("strut_jam_N", "strut_jam_N", "oleo_force_N", "oleo_jam"),
    ("strut_sever_N", "strut_sever_N", "oleo_force_N", "severed"),
])
def test_threshold_fires_exactly_once_when_exceeded(which, label, column, kind):
    limit = 39500.0
    s, t = simulate(_hard_landing(**{which: limit}), record_every=1)
    fired = [e for e in s.events if e["type"] == "threshold"]
    assert fired, "threshold never fired"
    per_strut = {}
    for e in fired:
        assert e["threshold"] == label
        per_strut.setdefault(e["strut"], []).append(e)
    for strut, evs in per_strut.items():
        assert len(evs) == 1, f"{strut} fired {len(evs)} times"
        e = evs[0]
        i = int(round(e["t_s"] / 0.001))
        assert t["t_s"][i] == pytest.approx(e["t_s"])
        # the step before was within the limit; at this step the force (taken before the failure
        # acts, which it does from this very step on) exceeded it
        assert e["force_N"] > limit >= t[f"{strut}_{column}"][i - 1]
        assert t[f"{strut}_failed"][i] == 1.0 and t[f"{strut}_failed"][i - 1] == 0.0
        fails = [x for x in s.events if x["type"] == "failure" and x["strut"] == strut]
        assert fails[0]["kind"] == kind and fails[0]["t_s"] == e["t_s"] and fails[0]["trigger"] == "threshold"
    # the left main, which hits first, is among them
    assert "left" in per_strut


def test_gentle_landing_severs_nothing():
    d = _hard_landing(strut_sever_N=39500.0)
    d["initial"].update(sink_rate_mps=0.4, wheel_height_m=0.02)
    s, _t = simulate(d, record_every=100)
    assert s.touchdown["sink_rate_mps"] < 0.6
    assert not [e for e in s.events if e["type"] in ("threshold", "failure")]


def test_after_contact_trigger_fires_at_touchdown_plus_delay():
    d = _hard_landing()
    d["initial"]["sink_rate_mps"] = 1.0
    d["failures"] = [f("nose", "tire_loss", trigger="after_contact", at_s=0.75)]
    s, _t = simulate(d, record_every=100)
    td = s.touchdown["t_s"]
    fail = [e for e in s.events if e["type"] == "failure"][0]
    assert td > 0.1
    assert abs(fail["t_s"] - (td + 0.75)) <= 0.001 + 1e-9
    assert fail["trigger"] == "after_contact"


def test_realtime_injection_takes_effect_at_the_next_step():
    sim = Simulation(load_scenario("assets/scenarios/half_thrust.toml"))
    sim.advance(3000)
    ev = sim.inject_failure(FailureSpec(strut="nose", kind="tire_blowout", severity=0.2))
    assert ev["t_s"] == pytest.approx(3.0) and ev["trigger"] == "now"
    assert sim.evaluate()[1][0, 9] == pytest.approx(0.2)  # D_PSI_T: spike already in the next derivative
    with pytest.raises(ConfigError, match="conflicts"):
        sim.inject_failure(FailureSpec(strut="nose", kind="tire_loss"))
    with pytest.raises(ConfigError, match="steerable"):
        sim.inject_failure(FailureSpec(strut="left", kind="shimmy", severity=0.1, frequency_hz=5.0))
    with pytest.raises(ConfigError, match="out of range"):
        sim.inject_failure(FailureSpec(strut="left", kind="oleo_spring", severity=5.0))
    with pytest.raises(ConfigError, match="braked"):
        sim.inject_failure(FailureSpec(strut="nose", kind="brake_jam", severity=0.5))
    n = len(sim.events)
    sim.advance(100)
    assert len([e for e in sim.events[:n] if e["type"] == "failure"]) == 1   # refused ones changed nothing


@pytest.mark.parametrize("items, expect", [
    ([f("left", "shimmy", 0.1, frequency_hz=5.0)], "steerable"),
    ([f("nose", "brake_jam", 0.5)], "braked"),
    ([f("nose", "tire_blowout", 0.3), f("nose", "tire_loss")], "conflicts"),
    ([f("left", "oleo_jam"), f("left", "oleo_spring", 0.5)], "conflicts"),
    ([f("left", "severed"), f("left", "brake_jam", 0.5)], "conflicts"),
    ([f("left", "oleo_spring", 3.5)], "out of range"),
    ([f("nose", "shimmy", 0.1)], "frequency_hz"),
    ([f("nose", "shimmy", 0.1, frequency_hz=50.0)], "frequency_hz"),
    ([f("tail", "tire_loss")], "no such strut"),
    ([f("left", "tire_loss", 0.5)], "takes no severity"),
    ([{"strut": "left", "kind": "tire_loss", "trigger": "at_time"}], "at_s"),
    ([{"strut": "left", "kind": "melt"}], "kind"),
    ([{"strut": "left", "kind": "tire_loss", "trigger": "now"}], "live injections"),
])
def test_impossible_failure_requests_are_refused(items, expect):
    with pytest.raises(ConfigError, match=expect):
        simulate(scen(items, duration=0.1))


def test_runway_excursions_are_events():
    """Rolling off the far end, or off an edge, is an event with where and how fast."""
    from conftest import simulate
    # at 40 m/s, 60 m before the end, no brakes: an overrun
    sim, _tel = simulate("rest.toml", ["initial.x_m=2440.0", "initial.forward_speed_mps=40.0", "duration_s=4"])
    ex = [e for e in sim.events if e["type"] == "excursion"]
    assert [e["where"] for e in ex] == ["overrun"]
    assert ex[0]["x_m"] > 2500.0 and 30.0 < ex[0]["speed_mps"] < 41.0
    assert ex[0]["t_s"] == pytest.approx((2500.0 - 2440.0) / 40.0, abs=0.15)
    # 20 m east of the centerline, a hard right steer: the right edge (45 m wide runway)
    sim, _tel = simulate("rest.toml", ["initial.y_m=20.0", "initial.forward_speed_mps=20.0",
                                       "controls.steering=1.0", "duration_s=4"])
    assert [e["where"] for e in sim.events if e["type"] == "excursion"] == ["right edge"]
    # staying on the runway: none
    sim, _tel = simulate("rest.toml", ["duration_s=3"])
    assert not [e for e in sim.events if e["type"] == "excursion"]


@pytest.mark.parametrize("sets, where", [
    (["initial.x_m=2440.0", "initial.forward_speed_mps=40.0"], "overrun"),
    (["initial.y_m=20.0", "initial.forward_speed_mps=20.0", "controls.steering=1.0"], "right edge"),
])
def test_excursions_are_found_at_the_steps_where_every_check_stopped_the_kernel(sets, where, monkeypatch):
    """On the ground the kernel stops at a 0.1 s excursion check only where the centre is off the
    runway (``STOP_EDGE``); before, the simulation stopped it at every check. The reference run
    makes the kernel stop at every check (a runway end before the threshold): the events, their
    steps and values, and the state must be the same, with far fewer kernel calls while on the
    runway (off it, every check stops the kernel in both)."""
    from sim_core import simulation
    scen = load_scenario(SCENARIOS / "rest.toml", parse_set_args(sets + ["duration_s=4"]))
    calls = []
    kernel_run = simulation.run_aircraft

    def counted(*args):
        calls.append(args[1])
        return kernel_run(*args)

    def every_check(*args):   # edge_x_m below 0: every check finds the centre off the runway
        calls.append(args[1])
        return kernel_run(*args[:-2], -1.0, args[-1])

    runs = {}
    for name, wrapper in (("kernel", counted), ("every check", every_check)):
        monkeypatch.setattr(simulation, "run_aircraft", wrapper)
        sim = Simulation(scen)
        calls.clear()
        sim.advance(4000)
        runs[name] = (sim, list(calls))   # the step each call started at
    (sim, starts), (ref, ref_starts) = runs["kernel"], runs["every check"]
    assert sim.step == ref.step == 4000
    assert [e["where"] for e in sim.events if e["type"] == "excursion"] == [where]
    assert sim.events == ref.events
    assert np.array_equal(sim.x, ref.x)
    off_step = round(next(e["t_s"] for e in sim.events if e["type"] == "excursion") / sim.dt)
    before = [s for s in starts if s < off_step]
    assert len(before) <= 3 and len([s for s in ref_starts if s < off_step]) >= off_step // 100, (starts, ref_starts)


def test_the_kernel_stops_at_the_first_edge_check_off_the_runway():
    """``run_aircraft`` with ``edge_every``: it stops at the first multiple of ``edge_every``
    steps (from its first step) at which the centre is past the far end, with the state an
    uninterrupted run has at that step; with ``edge_every`` 0 it runs through."""
    from sim_core.physics import kernel
    from sim_core.physics import layout as ix
    scen = load_scenario(SCENARIOS / "rest.toml",
                         parse_set_args(["initial.x_m=2440.0", "initial.forward_speed_mps=40.0"]))
    sim = Simulation(scen)
    sim.advance(10)   # past the contact events of the first steps
    ns = len(sim.strut_names)
    rec = np.empty((0, kernel.record_width(ns)))

    def run(n, every, x_max=2500.0):
        x = sim.x.copy()
        done, reason, _ = kernel.run_aircraft(x, sim.step, n, sim.dt, sim.B, sim.S, sim.P, sim.U, sim.flags,
                                              0, rec, 0, np.zeros((ns, 2)), every, x_max, 22.5)
        return x, done, reason

    xs = {}   # the centre after each 100 steps, uninterrupted runs
    for n in range(100, 3100, 100):
        x, done, reason = run(n, 0)
        assert (done, reason) == (n, ix.STOP_DONE)
        xs[n] = x
    first_off = min(n for n, x in xs.items() if x[ix.X_N] > 2500.0)
    assert 1000 <= first_off <= 2000   # 60 m at about 40 m/s
    x, done, reason = run(3000, 100)
    assert (done, reason) == (first_off, ix.STOP_EDGE)
    assert np.array_equal(x, xs[first_off])
    # checks every 300 steps: the first multiple of 300 off the runway
    x, done, reason = run(3000, 300)
    assert (done, reason) == (min(n for n in xs if n % 300 == 0 and n >= first_off), ix.STOP_EDGE)
    # the runway's end given as far away: no stop
    assert run(3000, 100, x_max=1e9)[1:] == (3000, ix.STOP_DONE)
