"""A wheel its brake locks skids instead of rolling: the friction limit columns of the telemetry
(``<strut>_mu_x``, ``_mu_y``), ``StrutView.wheel_locked`` live and in a replay, and the scene's
wheel, which stops turning.

The expected coefficients come from the bizjet's file (assets/aircraft/bizjet.toml): mains
mu_rolling 0.02, mu_brake_max 0.58, mu_kinetic 0.6 (full brakes reach mu_kinetic, thesis
Fig. 46); nose mu_rolling 0.02, no brake, mu_kinetic 0.6.
"""
from __future__ import annotations

import numpy as np
import pytest

from conftest import simulate
from sim_core.frames import snapshot_from_row
from sim_core.snapshot import wheel_locked
from station import scene as sc
from test_scene import _RecordingSceneApi

MAIN_ROLL, MAIN_BRAKE, MAIN_KIN = 0.02, 0.58, 0.6
NOSE_ROLL, NOSE_KIN = 0.02, 0.6


def rolling(brake_left=0.0, brake_right=0.0, failures=(), duration_s=1.0):
    """The bizjet rolling on a dry runway from 30 m/s, throttle closed."""
    sim, tel = simulate({
        "aircraft": "bizjet", "condition": "runway", "duration_s": duration_s, "record_hz": 100,
        "controls": {"throttle": 0.0, "flaps": "up", "brake_left": brake_left, "brake_right": brake_right},
        "initial": {"forward_speed_mps": 30.0}, "failures": list(failures)})
    return sim, tel


def view(snap, name):
    return next(v for v in snap.struts if v.name == name)


def test_the_predicate():
    assert wheel_locked(0.6, 0.6) and wheel_locked(0.4, 0.4)
    assert not wheel_locked(0.59, 0.6)
    assert not wheel_locked(0.0, 0.0)                 # no contact: airborne, never locked


def test_full_brakes_lock_the_mains_and_the_telemetry_says_why():
    sim, tel = rolling(1.0, 1.0)
    late = tel["t_s"] > 0.5
    assert tel["left_wow"][late].min() == 1.0 and tel["gs_mps"][-1] > 20.0   # still rolling
    for s in ("left", "right"):
        assert tel[f"{s}_mu_x"][late] == pytest.approx(min(MAIN_ROLL + MAIN_BRAKE, MAIN_KIN), abs=1e-9)
        assert tel[f"{s}_mu_y"][late] == pytest.approx(MAIN_KIN, abs=1e-9)
    assert tel["nose_mu_x"][late] == pytest.approx(NOSE_ROLL, abs=1e-9)
    assert tel["nose_mu_y"][late] == pytest.approx(NOSE_KIN, abs=1e-9)
    snap = sim.snapshot()
    assert view(snap, "left").wheel_locked and view(snap, "right").wheel_locked
    assert not view(snap, "nose").wheel_locked


def test_quarter_brakes_and_a_half_jammed_brake_roll():
    _, tel = rolling(0.25, 0.25)
    late = tel["t_s"] > 0.5
    assert tel["left_mu_x"][late] == pytest.approx(MAIN_ROLL + 0.25 * MAIN_BRAKE, abs=1e-9)   # 0.165
    sim, tel = rolling(failures=[{"strut": "right", "kind": "brake_jam", "severity": 0.5, "trigger": "init"}])
    late = tel["t_s"] > 0.5
    assert tel["right_mu_x"][late] == pytest.approx(MAIN_ROLL + 0.5 * MAIN_BRAKE, abs=1e-9)    # 0.31
    assert tel["left_mu_x"][late] == pytest.approx(MAIN_ROLL, abs=1e-9)
    assert not any(v.wheel_locked for v in sim.snapshot().struts)


def test_a_fully_jammed_brake_locks_its_wheel_only():
    sim, tel = rolling(failures=[{"strut": "right", "kind": "brake_jam", "severity": 1.0, "trigger": "init"}])
    snap = sim.snapshot()
    assert view(snap, "right").wheel_locked
    assert not view(snap, "left").wheel_locked and not view(snap, "nose").wheel_locked


def test_airborne_wheels_have_no_friction_and_are_not_locked():
    sim, tel = simulate({"aircraft": "bizjet", "duration_s": 0.2,
                         "controls": {"throttle": 0.6, "flaps": "up", "brake_left": 1.0, "brake_right": 1.0},
                         "initial": {"altitude_m": 100.0, "forward_speed_mps": 67.0}})
    for s in ("nose", "left", "right"):
        assert np.all(tel[f"{s}_mu_x"] == 0.0) and np.all(tel[f"{s}_mu_y"] == 0.0)
    assert not any(v.wheel_locked for v in sim.snapshot().struts)


def test_a_replay_row_gives_the_live_wheel_state():
    sim, tel = rolling(1.0, 0.0)
    row = {name: float(col[-1]) for name, col in tel.items()}
    live = sim.snapshot()
    assert row["t_s"] == pytest.approx(live.t_s)
    replay = snapshot_from_row(row, sim.scenario.aircraft)
    for v in live.struts:
        r = view(replay, v.name)
        assert r.wheel_locked == v.wheel_locked, v.name
        assert r.grip_ratio == pytest.approx(v.grip_ratio, abs=1e-9), v.name
    assert view(live, "left").wheel_locked and not view(live, "right").wheel_locked
    # a recording made before the friction columns: its wheels roll, its grip is whole
    old = {k: v for k, v in row.items() if not k.endswith(("_mu_x", "_mu_y"))}
    assert not any(v.wheel_locked for v in snapshot_from_row(old, sim.scenario.aircraft).struts)


def test_the_scene_stops_a_locked_wheel_and_turns_a_rolling_one():
    sim, _ = rolling(1.0, 0.0, duration_s=0.5)
    api = _RecordingSceneApi()
    scene = sc.StationScene(api, sim.scenario.aircraft, show_failures=False)
    spins = {}
    for _ in range(3):
        sim.advance(50)                                      # 50 ms at 1 ms steps: about 1.4 m
        scene.update(sim.snapshot())
        assert scene._errors == 0
        for name in ("nose", "left", "right"):
            spins.setdefault(name, []).append(api.nodes[f"/aircraft/gear/{name}/wheel/spin"].wxyz)
    assert view(sim.snapshot(), "left").wheel_locked
    assert len(set(spins["left"])) == 1                      # locked: never turned
    assert len(set(spins["right"])) == 3 and len(set(spins["nose"])) == 3
