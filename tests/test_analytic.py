"""Analytic checks of the physics: statics, a single strut, torque-free rotation, frame round
trips, the friction inequality, static holding and breakaway (docs/model.md)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import tomli_w
from hypothesis import given, settings, strategies as st

from conftest import ROOT, at, simulate
from sim_core.params import load_aircraft
from sim_core.physics import rotations as rot

G = 9.80665


def test_static_equilibrium_sums():
    sim, tel = simulate("rest.toml", record_every=100)
    ac = sim.aircraft
    weight = ac.mass.mass_kg * ac.mass.gravity_mps2
    normals = sum(tel[f"{s}_normal_force_N"][-1] for s in ac.strut_names)
    assert normals == pytest.approx(weight, rel=1e-4)
    # with no thrust and no airspeed, the gear's moments about the CG must vanish at rest
    for m in ("gear_Mx_Nm", "gear_My_Nm", "gear_Mz_Nm"):
        assert abs(tel[m][-1]) < 1e-4 * weight
    # and the gear force, in earth axes, is purely vertical: no friction left over
    th = math.radians(tel["theta_deg"][-1])
    horizontal = tel["gear_Fx_N"][-1] * math.cos(th) + tel["gear_Fz_N"][-1] * math.sin(th)
    assert abs(horizontal) < 1e-3 * weight


def _pogo(tmp_path, *, k1=2.0e5, k2=8.0e5, m2=30.0, mass=2000.0):
    """A one-strut fixture: the strut right under the CG, no preload, no aerodynamics."""
    ac = {
        "name": "pogo",
        "mass": {"mass_kg": mass, "Ixx_kg_m2": 1e6, "Iyy_kg_m2": 1e6, "Izz_kg_m2": 1e6},
        "gear": {"only": {
            "attach_b_m": [0.0, 0.0, 0.0], "hub_unloaded_m": 1.0, "hub_min_m": 0.5,
            "k_oleo_N_per_m": k1, "c_oleo_N_s_per_m": 2.0e4, "oleo_threshold_N": 0.0,
            "k_tire_N_per_m": k2, "tire_radius_m": 0.3, "rim_radius_m": 0.15, "wheel_mass_kg": m2,
            "mu_rolling": 0.02, "mu_kinetic": 0.6}},
    }
    path = tmp_path / "pogo.toml"
    path.write_text(tomli_w.dumps(ac))
    return path


def test_single_strut_drop_compresses_to_w_over_k(tmp_path):
    k1, k2, m2, mass = 2.0e5, 8.0e5, 30.0, 2000.0
    path = _pogo(tmp_path, k1=k1, k2=k2, m2=m2, mass=mass)
    scen = {"aircraft": str(path), "duration_s": 10.0, "initial": {"wheel_height_m": 0.05, "euler_deg": [0, 0, 0]},
            "controls": {"flaps": "up"}}
    _sim, tel = simulate(scen, record_every=100)
    body_weight = (mass - m2) * G
    assert 1.0 - tel["only_hub_dist_m"][-1] == pytest.approx(body_weight / k1, rel=1e-6)
    tire_defl = 0.3 - (tel["only_ground_dist_m"][-1] - tel["only_hub_dist_m"][-1])
    assert tire_defl == pytest.approx(mass * G / k2, rel=1e-6)
    assert tel["only_tire_force_N"][-1] == pytest.approx(mass * G, rel=1e-9)
    assert tel["only_oleo_force_N"][-1] == pytest.approx(body_weight, rel=1e-9)
    # it stayed upright and did not drift
    assert abs(tel["theta_deg"][-1]) < 1e-9 and abs(tel["x_m"][-1] - tel["x_m"][0]) < 1e-9


def _inertia(I):
    return np.array([[I[0], 0.0, -I[3]], [0.0, I[1], 0.0], [-I[3], 0.0, I[2]]])


def test_torque_free_rotation_conserves_energy_and_momentum(tmp_path):
    I = (3.0, 5.0, 6.5, 0.8)  # Ixx, Iyy, Izz, Ixz
    ac = {"name": "tumbler", "mass": {"mass_kg": 10.0, "Ixx_kg_m2": I[0], "Iyy_kg_m2": I[1],
                                      "Izz_kg_m2": I[2], "Ixz_kg_m2": I[3]}}
    path = tmp_path / "tumbler.toml"
    path.write_text(tomli_w.dumps(ac))
    scen = {"aircraft": str(path), "duration_s": 30.0,
            "initial": {"altitude_m": 10000.0, "euler_deg": [10.0, 20.0, 30.0], "body_rates_degps": [30.0, -20.0, 45.0]},
            "controls": {"gear_down": False, "flaps": "up"}}
    _sim, tel = simulate(scen, record_every=100)
    inertia = _inertia(I)
    w = np.radians(np.stack([tel["p_degps"], tel["q_degps"], tel["r_degps"]], axis=1))
    energy = 0.5 * np.einsum("ni,ij,nj->n", w, inertia, w)
    h_b = w @ inertia.T
    h_e = np.array([rot.dcm_from_euler(*np.radians([a, b, c])) @ h
                    for a, b, c, h in zip(tel["phi_deg"], tel["theta_deg"], tel["psi_deg"], h_b)])
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-9
    assert np.max(np.linalg.norm(h_e - h_e[0], axis=1)) / np.linalg.norm(h_e[0]) < 1e-9
    assert len(energy) == 301


angles = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.55, 1.55), st.floats(-math.pi, math.pi))


@settings(max_examples=200, deadline=None)
@given(angles)
def test_euler_quaternion_matrix_round_trip(e):
    phi, theta, psi = e
    q = rot.quat_from_euler(phi, theta, psi)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    back = rot.euler_from_quat(*q)
    m1 = rot.dcm_from_euler(*back)
    m2 = rot.dcm_from_euler(phi, theta, psi)
    assert np.allclose(m1, m2, atol=1e-9)           # same attitude (angles may wrap)
    assert np.allclose(rot.dcm(q), m2, atol=1e-12)   # quaternion and Euler matrices agree
    assert np.allclose(m2 @ m2.T, np.eye(3), atol=1e-12)
    assert math.isclose(np.linalg.det(m2), 1.0, rel_tol=1e-12)
    # vectorised versions agree with the scalar ones
    qa = np.array([q])
    assert np.allclose(rot.euler_from_quat_array(qa)[0], back, atol=1e-12)
    assert np.allclose(rot.dcm_array(qa)[0], m2, atol=1e-12)


def _libm_euler(q0, q1, q2, q3):
    s = 2.0 * (q0 * q2 - q3 * q1)
    s = s if math.isnan(s) else min(1.0, max(-1.0, s))
    return (math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2)), math.asin(s),
            math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3)))


def test_the_euler_angle_arrays_are_libms_bit_for_bit():
    """The telemetry's Euler angles (``euler_angle_array``, ``euler_from_quat_array``) are libm's
    atan2 and asin of each row, bit for bit, as the compiled ``euler_from_quat`` gives them, for
    unit and non-unit quaternions, a column slice of a wider array, and a NaN row (theta NaN, not
    clamped to -90 deg). numpy's own arctan2 and arcsin differ from libm's in the last bit for
    some 8 % of values on a processor with AVX-512, which failed the sweep's bit-for-bit scan
    test there (25 Dec 2026)."""
    rng = np.random.default_rng(11)
    q = rng.normal(size=(3000, 4))
    q[:2000] /= np.linalg.norm(q[:2000], axis=1, keepdims=True)
    q[5] = [math.nan, 0.1, 0.2, 0.3]
    q[6] = [0.5, 0.1, math.inf, 0.3]
    wide = np.hstack([rng.normal(size=(len(q), 3)), q])   # the rows' quaternion columns, a slice
    want = np.array([_libm_euler(*row) for row in q])
    for arr in (q, wide[:, 3:7]):
        for j in range(3):
            got = rot.euler_angle_array(arr, j)
            assert np.array_equal(got.view(np.int64), want[:, j].view(np.int64)), j
        assert np.array_equal(rot.euler_from_quat_array(arr), want, equal_nan=True)
    assert math.isnan(rot.euler_angle_array(q[5:6], 1)[0])
    assert math.isnan(rot.euler_from_quat(*q[5])[1])          # the scalar function keeps the NaN too
    assert rot.euler_from_quat(*q[6]) == tuple(want[6])
    with pytest.raises(ValueError, match="j must be"):
        rot.euler_angle_array(q, 3)
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        rot.euler_angle_array(q[:, :3], 0)


def test_friction_never_exceeds_coulomb_limit():
    """Rolling at speed with full left brake, steering and a crosswind: every step obeys
    |F_friction| <= mu_kinetic F_normal."""
    scen = {"aircraft": "bizjet", "duration_s": 12.0,
            "environment": {"wind_speed_mps": 10.0, "wind_from_deg": 90.0},
            "initial": {"forward_speed_mps": 15.0},
            "controls": {"throttle": 0.3, "brake_left": 1.0, "brake_right": 0.3, "steering": 0.7, "flaps": "up"}}
    sim, tel = simulate(scen, record_every=1)
    for s in sim.strut_names:
        mu_k = sim.aircraft.strut(s).mu_kinetic
        f = np.hypot(tel[f"{s}_roll_force_N"], tel[f"{s}_side_force_N"])
        assert np.all(f <= mu_k * tel[f"{s}_normal_force_N"] * (1 + 1e-9) + 1e-9)
    # and the braking really saturated at some point on the left main
    lim = 0.6 * tel["left_normal_force_N"]
    assert np.any(np.hypot(tel["left_roll_force_N"], tel["left_side_force_N"]) > 0.999 * lim)


def test_brakes_hold_against_20_percent_thrust_for_60_s():
    scen = {"aircraft": "bizjet", "duration_s": 60.0,
            "controls": {"throttle": 0.2, "brake_left": 1.0, "brake_right": 1.0, "flaps": "up"}}
    _sim, tel = simulate(scen, record_every=100)
    t = tel["t_s"]
    settled = t >= 3.0  # after the release from "wheels just touching"
    x, y = tel["x_m"][settled], tel["y_m"][settled]
    assert np.max(np.abs(x - x[0])) < 0.01
    assert np.max(np.abs(y - y[0])) < 0.01
    # no creep at the end either: velocity essentially zero
    assert abs(tel["gs_mps"][-1]) < 1e-4


def test_released_brakes_break_away_at_half_thrust():
    scen = {"aircraft": "bizjet", "duration_s": 9.0,
            "controls": {"throttle": 0.5, "brake_left": 1.0, "brake_right": 1.0, "flaps": "up",
                         "schedule": [{"t_s": 5.0, "brake_left": 0.0, "brake_right": 0.0}]}}
    _sim, tel = simulate(scen, record_every=10)
    assert at(tel, "gs_mps", 4.9) < 0.01        # held by the brakes
    assert at(tel, "gs_mps", 9.0) > 3.0         # released: off it goes (about 1.1 m/s^2)
    assert at(tel, "brake_left", 6.0) == 0.0


def test_raked_and_splayed_struts_still_balance():
    """Struts that are not perpendicular to the body (nose raked 10 deg, mains splayed 5 deg)."""
    sets = ["aircraft.gear.nose.sdl_angles_deg=[0.0, 10.0, 0.0]",
            "aircraft.gear.left.sdl_angles_deg=[-5.0, 0.0, 0.0]",
            "aircraft.gear.right.sdl_angles_deg=[5.0, 0.0, 0.0]"]
    sim, tel = simulate("rest.toml", sets=sets, record_every=100)
    weight = sim.aircraft.mass.mass_kg * sim.aircraft.mass.gravity_mps2
    normals = sum(tel[f"{s}_normal_force_N"][-1] for s in sim.strut_names)
    assert normals == pytest.approx(weight, rel=1e-4)
    assert abs(tel["gs_mps"][-1]) < 1e-4 and abs(tel["phi_deg"][-1]) < 1e-6
    # the tire force acts along the SDL: the normal force is its vertical part [2.35]
    sdl = sim.aircraft.strut("nose").sdl_down_b()
    leb = rot.dcm_from_euler(*np.radians([tel["phi_deg"][-1], tel["theta_deg"][-1], tel["psi_deg"][-1]]))
    assert tel["nose_normal_force_N"][-1] == pytest.approx((leb @ sdl)[2] * tel["nose_tire_force_N"][-1], rel=1e-9)


def test_nose_steering_fades_with_speed_and_turns_the_aircraft():
    ac = load_aircraft("bizjet")
    nose = ac.strut("nose")
    v0, v1, smax = nose.steer_fade_start_mps, nose.steer_fade_end_mps, math.radians(nose.steer_max_deg)
    for speed in (2.0, 0.5 * (v0 + v1), v1 + 5.0):
        scen = {"aircraft": "bizjet", "duration_s": 0.05, "initial": {"forward_speed_mps": speed},
                "controls": {"steering": 0.5, "flaps": "up"}}
        _sim, tel = simulate(scen, record_every=1)
        gs = tel["gs_mps"][-1]
        fade = 1.0 if gs <= v0 else (0.0 if gs >= v1 else 1.0 - (gs - v0) / (v1 - v0))
        assert tel["nose_turn_angle_rad"][-1] == pytest.approx(0.5 * smax * fade, abs=1e-9)
        assert tel["left_turn_angle_rad"][-1] == 0.0
    scen = {"aircraft": "bizjet", "duration_s": 8.0, "initial": {"forward_speed_mps": 4.0},
            "controls": {"steering": 0.5, "throttle": 0.1, "flaps": "up"}}
    _sim, tel = simulate(scen, record_every=100)
    assert tel["psi_deg"][-1] > 20.0          # right tiller: heading increases (turns right)
    # differential braking steers too (against the straight nose wheel's grip): the right brake
    # pulls the nose right, the left brake left
    for side, sign in (("brake_right", 1.0), ("brake_left", -1.0)):
        scen = {"aircraft": "bizjet", "duration_s": 5.0, "initial": {"forward_speed_mps": 15.0},
                "controls": {side: 0.6, "flaps": "up"}}
        _sim, tel = simulate(scen, record_every=100)
        assert sign * tel["psi_deg"][-1] > 0.1
