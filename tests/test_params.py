"""Aircraft files: loading, validation with clear errors, exact round trips."""
from __future__ import annotations

import copy
import dataclasses

import pytest
import tomli_w
from hypothesis import given, settings, strategies as st

from sim_core.config import ConfigError, read_toml
from sim_core.params import (AIRCRAFT_DIR, aircraft_from_dict, aircraft_to_dict, load_aircraft,
                             save_aircraft)


@pytest.fixture(scope="module")
def raw():
    return read_toml(AIRCRAFT_DIR / "bizjet.toml")


@pytest.mark.parametrize("name", ["bizjet", "brick"])
def test_shipped_aircraft_round_trip_exactly(tmp_path, name):
    ac = load_aircraft(name)
    path = tmp_path / f"{name}.toml"
    save_aircraft(ac, path, header="saved by a test")
    back = load_aircraft(str(path))
    assert dataclasses.replace(back, source=ac.source) == ac
    assert aircraft_to_dict(back) == aircraft_to_dict(ac)
    # and a second save is byte-identical
    path2 = tmp_path / "again.toml"
    save_aircraft(back, path2, header="saved by a test")
    assert path.read_bytes() == path2.read_bytes()


@settings(max_examples=50, deadline=None)
@given(st.floats(1e3, 1e7), st.floats(0.0, 1e6), st.floats(0.15, 0.5))
def test_round_trip_of_arbitrary_values(k1, c1, radius):
    data = read_toml(AIRCRAFT_DIR / "bizjet.toml")
    data["gear"]["left"].update(k_oleo_N_per_m=k1, c_oleo_N_s_per_m=c1, tire_radius_m=radius)
    ac = aircraft_from_dict(data, "x.toml")
    again = aircraft_from_dict(__import__("tomllib").loads(tomli_w.dumps(aircraft_to_dict(ac))), "x.toml")
    assert again == ac


def test_strut_table(raw):
    ac = aircraft_from_dict(raw, "bizjet.toml")
    assert ac.strut_names == ("nose", "left", "right")
    nose = ac.strut("nose")
    assert nose.steerable and nose.brake == "none"
    assert ac.strut("left").brake == "left" and ac.strut("right").brake == "right"
    assert ac.body_mass_kg == pytest.approx(6218.0 - 140.0)


@pytest.mark.parametrize("path, value, field, words", [
    (("mass", "mass_kg"), -1.0, "mass.mass_kg", [">"]),
    (("mass", "Ixx_kg_m2"), 0.0, "mass.Ixx_kg_m2", [">"]),
    (("gear", "nose", "tire_radius_m"), 0.0, "gear.nose.tire_radius_m", [">"]),
    (("gear", "nose", "tire_radius_m"), -0.1, "gear.nose.tire_radius_m", [">"]),
    (("gear", "left", "hub_min_m"), 0.96, "gear.left.hub_min_m", ["hub_unloaded_m"]),
    (("gear", "left", "rim_radius_m"), 0.3, "gear.left.rim_radius_m", ["tire_radius_m"]),
    (("gear", "left", "wheel_mass_kg"), -60.0, "gear.left.wheel_mass_kg", [">"]),
    (("gear", "left", "mu_rolling"), 0.9, "gear.left.mu_rolling", ["mu_kinetic"]),
    (("gear", "left", "brake"), "middle", "gear.left.brake", ["none", "left", "right"]),
    (("gear", "left", "steerable"), "yes", "gear.left.steerable", ["true or false"]),
    (("gear", "left", "attach_b_m"), [1.0, 2.0], "gear.left.attach_b_m", ["3 numbers"]),
    (("gear", "left", "sdl_angles_deg"), [0.0, 100.0, 0.0], "gear.left.sdl_angles_deg", ["never touch"]),
    (("gear", "left", "k_oleo_N_per_m"), float("nan"), "gear.left.k_oleo_N_per_m", ["finite"]),
    (("gear", "left", "spring"), 1.0, "gear.left.spring", ["unknown key"]),
    (("mass", "Ixz_kg_m2"), 60000.0, "mass.Ixz_kg_m2", ["non-positive"]),
])
def test_bad_values_name_file_field_and_value(raw, path, value, field, words):
    data = copy.deepcopy(raw)
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as exc:
        aircraft_from_dict(data, "planes/odd.toml")
    msg = str(exc.value)
    assert msg.startswith("planes/odd.toml: ") and field in msg and "\n" not in msg
    assert repr(value)[:8] in msg or str(value) in msg
    for w in words:
        assert w in msg


def test_missing_required_key(raw):
    data = copy.deepcopy(raw)
    del data["gear"]["nose"]["k_tire_N_per_m"]
    with pytest.raises(ConfigError, match=r"gear\.nose\.k_tire_N_per_m = None: is missing"):
        aircraft_from_dict(data, "a.toml")
    data = copy.deepcopy(raw)
    del data["mass"]
    with pytest.raises(ConfigError, match="mass"):
        aircraft_from_dict(data, "a.toml")


def test_wheels_heavier_than_aircraft(raw):
    data = copy.deepcopy(raw)
    data["mass"]["mass_kg"] = 100.0
    with pytest.raises(ConfigError, match="sum of the wheel masses"):
        aircraft_from_dict(data, "a.toml")


def test_read_toml_sees_a_rewritten_file_and_hands_out_copies(tmp_path):
    """Parsed files are cached by their content (a sweep loads the same files per variant): a
    file rewritten at once, even to the same length, is parsed afresh, and what a caller
    changes in the table it got does not reach the next reader."""
    p = tmp_path / "a.toml"
    p.write_text("x = 1\n[t]\ny = [1, 2]\n")
    first = read_toml(p)
    first["t"]["y"].append(3)
    first["x"] = 99
    assert read_toml(p) == {"x": 1, "t": {"y": [1, 2]}}
    p.write_text("x = 2\n[t]\ny = [1, 2]\n")   # same size, within the same clock tick
    assert read_toml(p)["x"] == 2
    p.write_text("x = = 2\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        read_toml(p)
    p.write_bytes(b"x = \"\xff\"\n")
    with pytest.raises(ConfigError, match="cannot be read"):
        read_toml(p)
    with pytest.raises(ConfigError, match="is a directory"):
        read_toml(tmp_path)
    with pytest.raises(ConfigError, match="file not found"):
        read_toml(tmp_path / "missing.toml")


def test_read_toml_from_many_threads_at_once(tmp_path):
    """The station's threads load files too: many threads reading more files than the cache
    holds get each file's own table and no error."""
    from concurrent.futures import ThreadPoolExecutor
    paths = []
    for i in range(150):
        p = tmp_path / f"f{i}.toml"
        p.write_text(f"i = {i}\n")
        paths.append(p)
    with ThreadPoolExecutor(8) as pool:
        got = list(pool.map(lambda p: read_toml(p)["i"], paths * 4))
    assert got == list(range(150)) * 4


def test_validated_tables_are_reused_only_for_the_same_values_of_the_same_types():
    """``config.from_dict`` keeps what each distinct table gave (a sweep builds the same tables
    for every variant). An equal-looking table of other types or signs is checked afresh: a
    whole-number field refuses 2.0 after 2 was accepted, a number field refuses true after 1,
    -0.0 stays -0.0 after 0.0; an error is raised every time, naming the file it came from."""
    import math

    from sim_core.config import from_dict
    from sim_core.params import MassParams
    from sim_core.scenario import Environment
    seeded = from_dict(Environment, {"turbulence_seed": 2}, "a.toml", "environment")
    assert seeded.turbulence_seed == 2
    assert from_dict(Environment, {"turbulence_seed": 2}, "b.toml", "environment") == seeded
    with pytest.raises(ConfigError, match="whole number"):
        from_dict(Environment, {"turbulence_seed": 2.0}, "a.toml", "environment")
    mass = {"mass_kg": 5000.0, "Ixx_kg_m2": 1.0e4, "Iyy_kg_m2": 2.0e4, "Izz_kg_m2": 3.0e4}
    assert from_dict(MassParams, {**mass, "Ixz_kg_m2": 1}, "a.toml", "mass").Ixz_kg_m2 == 1.0
    with pytest.raises(ConfigError, match="must be a number"):
        from_dict(MassParams, {**mass, "Ixz_kg_m2": True}, "a.toml", "mass")
    assert math.copysign(1.0, from_dict(MassParams, {**mass, "Ixz_kg_m2": 0.0}).Ixz_kg_m2) == 1.0
    assert math.copysign(1.0, from_dict(MassParams, {**mass, "Ixz_kg_m2": -0.0}).Ixz_kg_m2) == -1.0
    for file in ("a.toml", "b.toml", "a.toml"):   # a refused table is refused again, each time
        with pytest.raises(ConfigError, match=f"{file}: mass.Ixz_kg_m2"):
            from_dict(MassParams, {**mass, "Ixz_kg_m2": 2.0e4}, file, "mass")
    # a value no TOML file holds (here a numpy number) is checked, and not kept
    import numpy as np
    assert from_dict(MassParams, {**mass, "Ixz_kg_m2": np.float64(3.0)}).Ixz_kg_m2 == 3.0


def test_copy_tree_is_a_deep_copy():
    """``config.copy_tree`` (the tables' copy for each variant) shares nothing that can change."""
    from sim_core.config import copy_tree
    tree = {"a": {"b": [1, 2.5, {"c": "x"}], "t": (1, [2])}, "d": [[0.0]]}
    out = copy_tree(tree)
    assert out == tree
    out["a"]["b"][2]["c"] = "y"
    out["a"]["b"].append(3)
    out["a"]["t"][1].append(9)
    out["d"][0][0] = 1.0
    assert tree == {"a": {"b": [1, 2.5, {"c": "x"}], "t": (1, [2])}, "d": [[0.0]]}


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (-0.0, -0.0, -0.0), (0.0, -0.0, 0.0), (3.0, -7.5, 12.0)])
def test_strut_axes_are_the_rotation_of_their_angles_bit_for_bit(angles):
    """``strut_axes_b`` (kept per angles) gives the columns of the rotation of exactly its angles,
    bit for bit, whatever was asked for before, as new arrays each time."""
    import math

    import numpy as np

    from sim_core.physics.rotations import dcm_from_euler
    sp = load_aircraft("bizjet").gear[0]
    for a in ((0.0, 0.0, 0.0), (-0.0, -0.0, -0.0), angles):   # the cache filled with the others first
        got = dataclasses.replace(sp, sdl_angles_deg=a).strut_axes_b()
    ref = dcm_from_euler(*(math.radians(x) for x in angles))
    bits = lambda v: [float(x).hex() for x in v]  # noqa: E731
    assert [bits(c) for c in got] == [bits(ref[:, j]) for j in range(3)]
    got[0][0] = 99.0   # new arrays: the kept rotation is not changed
    assert dataclasses.replace(sp, sdl_angles_deg=angles).strut_axes_b()[0][0] != 99.0
