"""A wheel its brake locks skids instead of rolling: the friction limit columns of the telemetry
(``<strut>_mu_x``, ``_mu_y``), ``StrutView.wheel_locked`` live and in a replay, and the scene's
wheel, which stops turning. A wheel on standing water above its hydroplaning speed hydroplanes
(``StrutView.hydroplaning``), live and in a replay; the instructor's status says both.

The expected coefficients come from the bizjet's file (assets/aircraft/bizjet.toml): mains
mu_rolling 0.02, mu_brake_max 0.58, mu_kinetic 0.6 (full brakes reach mu_kinetic, thesis
Fig. 46); nose mu_rolling 0.02, no brake, mu_kinetic 0.6. Hydroplaning (docs/runway.md): water
deeper than 3 mm, above Horne's 9 sqrt(p) kt (49.7 m/s at the bizjet's 115 psi), leaves 0.05 of
the dry grip.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT, simulate
from sim_core import telemetry
from sim_core.commands import SetRunway
from sim_core.frames import Frame, RunInfo, frames_from_recording, snapshot_from_row
from sim_core.runner import run_scenario
from sim_core.scenario import scenario_from_dict
from sim_core.runway import parse_runway
from sim_core.snapshot import hydroplaning, wheel_locked
from station import scene as sc
from station import views as V
from test_scene import _RecordingSceneApi

MAIN_ROLL, MAIN_BRAKE, MAIN_KIN = 0.02, 0.58, 0.6
NOSE_ROLL, NOSE_KIN = 0.02, 0.6


def rolling(brake_left=0.0, brake_right=0.0, failures=(), duration_s=1.0, speed_mps=30.0, runway=None):
    """The bizjet rolling from ``speed_mps`` (a dry runway unless told), throttle closed."""
    raw = {"aircraft": "bizjet", "condition": "runway", "duration_s": duration_s, "record_hz": 100,
           "controls": {"throttle": 0.0, "flaps": "up", "brake_left": brake_left, "brake_right": brake_right},
           "initial": {"forward_speed_mps": speed_mps}, "failures": list(failures)}
    if runway is not None:
        raw["runway"] = runway
    return simulate(raw)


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


WATER = {"contaminant": "water", "depth_mm": 6.0}


def test_the_hydroplaning_predicate():
    assert hydroplaning(0.03, 0.6, True, 0.05)                  # 0.05 of 0.6
    assert not hydroplaning(0.031, 0.6, True, 0.05)
    assert not hydroplaning(0.03, 0.6, False, 0.05)             # not flooded: only a slippery runway
    assert not hydroplaning(0.0, 0.6, True, 0.05)               # no contact


def test_on_standing_water_the_wheels_hydroplane_fast_and_grip_slow():
    sim, tel = rolling(speed_mps=60.0, runway=WATER)
    assert tel["gs_mps"][-1] > 49.7 + 1.0                       # still above the hydroplaning speed
    late = tel["t_s"] > 0.5
    for s in ("nose", "left", "right"):
        assert tel[f"{s}_mu_y"][late] == pytest.approx(0.05 * MAIN_KIN, abs=1e-9)
    snap = sim.snapshot()
    assert all(v.hydroplaning for v in snap.struts)
    assert all(v.grip_ratio == pytest.approx(0.05) for v in snap.struts)
    sim, tel = rolling(speed_mps=40.0, runway=WATER)            # below it: wet grip, no hydroplaning
    assert not any(v.hydroplaning for v in sim.snapshot().struts)
    assert tel["left_mu_y"][-1] > 0.2 * MAIN_KIN


def test_a_replay_row_on_standing_water_hydroplanes_as_the_live_run_did():
    sim, tel = rolling(brake_left=1.0, speed_mps=60.0, runway=WATER)
    row = {name: float(col[-1]) for name, col in tel.items()}
    live = sim.snapshot()
    assert all(v.hydroplaning for v in live.struts)
    replay = snapshot_from_row(row, sim.scenario.aircraft, runway=parse_runway(WATER))
    for v in live.struts:
        r = view(replay, v.name)
        assert r.hydroplaning == v.hydroplaning and r.wheel_locked == v.wheel_locked, v.name
    # the same friction on a runway the replay does not know to be flooded: no hydroplaning
    assert not any(v.hydroplaning for v in snapshot_from_row(row, sim.scenario.aircraft).struts)


def test_wet_ice_beside_standing_water_is_slippery_not_hydroplaning():
    # wet ice's friction ratio is 0.02 / 0.40 = 0.05, the hydroplaning ratio's value: only the
    # third the wheel is on tells the two apart (the bizjet starts in the touchdown third)
    ice_first = {"contaminant": ["wet_ice", "water", "water"], "depth_mm": [0.0, 6.0, 6.0]}
    sim, tel = rolling(speed_mps=60.0, runway=ice_first)
    assert tel["x_m"][-1] < 2500.0 / 3.0
    assert tel["left_mu_y"][-1] == pytest.approx(0.05 * MAIN_KIN, abs=1e-9)
    row = {name: float(col[-1]) for name, col in tel.items()}
    for snap in (sim.snapshot(), snapshot_from_row(row, sim.scenario.aircraft, runway=parse_runway(ice_first))):
        assert not any(v.hydroplaning for v in snap.struts)
    water_first = {"contaminant": ["water", "wet_ice", "wet_ice"], "depth_mm": [6.0, 0.0, 0.0]}
    sim, tel = rolling(speed_mps=60.0, runway=water_first)
    row = {name: float(col[-1]) for name, col in tel.items()}
    for snap in (sim.snapshot(), snapshot_from_row(row, sim.scenario.aircraft, runway=parse_runway(water_first))):
        assert all(v.hydroplaning for v in snap.struts)


def test_a_recorded_run_replays_hydroplaning_until_the_instructor_dries_the_runway(tmp_path):
    scen = scenario_from_dict({
        "aircraft": "bizjet", "condition": "runway", "duration_s": 2.0, "record_hz": 100, "runway": WATER,
        "controls": {"throttle": 0.0, "flaps": "up"}, "initial": {"forward_speed_mps": 60.0}},
        ROOT / "assets" / "scenarios" / "inline.toml")
    run_scenario(scen, tmp_path / "r", commands=[(1000, SetRunway.of())])      # dry from t = 1 s
    tel = telemetry.read_csv(tmp_path / "r" / "telemetry.csv")
    cols = tuple(tel)
    events = [json.loads(line) for line in (tmp_path / "r" / "events.jsonl").read_text().splitlines()]
    info = RunInfo(run_id="r", condition=scen.condition, aircraft=scen.aircraft, columns=cols, dt_s=scen.dt_s,
                   record_every=scen.record_every, runway=scen.runway)
    wet, dry = frames_from_recording(np.column_stack([tel[c] for c in cols]), cols, events, info, [0.9, 1.5])
    assert all(v.hydroplaning for v in wet.snap.struts)
    assert "HYDROPLANING" in V.status_md(wet)
    assert not any(v.hydroplaning for v in dry.snap.struts)
    assert all(v.grip_ratio == pytest.approx(1.0) for v in dry.snap.struts)


def _status(sim) -> str:
    return V.status_md(Frame(seq=1, status="running", run=None, snap=sim.snapshot()))


def test_the_instructor_is_told_which_wheel_skids_or_hydroplanes():
    sim, _ = rolling(brake_left=1.0)
    text = _status(sim)
    assert "Left main" in text and "brake-locked skid" in text and "HYDROPLANING" not in text
    left = text[text.index("Left main"):].split(",")[0]
    right = text[text.index("Right main"):].split(",")[0].split("  \n")[0]
    assert "brake-locked skid" in left and "WOW" in left
    assert "skid" not in right and "WOW" in right
    sim, _ = rolling(speed_mps=60.0, runway=WATER)
    assert _status(sim).count("HYDROPLANING") == 3
    sim, _ = simulate({"aircraft": "bizjet", "duration_s": 0.1, "controls": {"throttle": 0.6, "flaps": "up"},
                       "initial": {"altitude_m": 100.0, "forward_speed_mps": 67.0}})
    assert "WOW" not in _status(sim) and "skid" not in _status(sim)
