"""The batch kernel's derivative (``kernel.eval_block``, RK4's first stage with every diagnostic
at a step that records a row; ``eval_block_step``, the first stage of the other steps, with what
the step reads; ``eval_block_stage``, the later stages) gives every lane exactly what the
single-aircraft derivative (``kernel.diagnostics``) gives that aircraft alone: the state
derivative, the strut and global diagnostics it fills, the contact flags and the threshold
flag, bit for bit.

The sweep's byte-identity tests (tests/test_sweep.py) cover the states a sweep reaches; this
one puts side by side, in one block, the branches of the strut that a sweep seldom takes: a
wheel folding up or failed to deploy, a severed strut, a lost tire on its rim, a jammed oleo at
its stop, a jammed brake, steering, shimmy and a blowout's spike, with neighbouring lanes in
other cases (the vectorised loops compute every case and keep each lane's own)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from sim_core.physics import kernel, layout as ix
from sim_core.physics.layout import DIAG_ALL, DIAG_NONE, DIAG_STEP
from sim_core.scenario import load_scenario
from sim_core.simulation import Simulation

SCEN = ROOT / "assets" / "scenarios"
BLK = kernel.BATCH_BLOCK
MODES = pytest.mark.parametrize("diag", [DIAG_ALL, DIAG_STEP, DIAG_NONE],
                                ids=["first stage with a row", "first stage", "later stages"])
# what DIAG_STEP fills of a strut's diagnostics (the weight on wheels, the threshold forces that
# the peaks keep too, the friction limits of the bristle projection); it leaves the others as
# they were
STEP_DIAG = [ix.D_WOW, ix.D_F_OLEO, ix.D_F_TIRE, ix.D_MU_X, ix.D_MU_Y]
OTHER_DIAG = [j for j in range(ix.N_STRUT_DIAG) if j not in STEP_DIAG]


def _states():
    """(name, x, t, B, S, P, U): a rolling aircraft, one at rest, one in the air on approach,
    and the failures' branches applied to them."""
    roll = Simulation(load_scenario(SCEN / "half_thrust.toml"))
    roll.advance(1500)
    rest = Simulation(load_scenario(SCEN / "rest.toml"))
    rest.advance(500)
    air = Simulation(load_scenario(SCEN / "short_approach.toml"))
    air.advance(200)
    base = {"roll": roll, "rest": rest, "air": air}
    out = []

    def add(name, src, x=None, S=None, U=None):
        sim = base[src]
        out.append((name, (sim.x if x is None else x).copy(), sim.t, sim.B.copy(),
                    (sim.S if S is None else S).copy(), sim.P.copy(), (sim.U if U is None else U).copy()))

    for src in base:
        add(src, src)
    nose, left, right = 0, 1, 2
    assert [n.lower() for n in roll.strut_names][:3] == ["nose", "left", "right"]
    for src in ("roll", "air"):
        x = base[src].x.copy()
        x[ix.GEAR] = 0.4   # folding up: no strut deployed, every wheel drawn part-way into its bay
        add(f"{src} gear at 0.4", src, x=x)
        S = base[src].S.copy()
        S[nose, ix.SP_ACTIVE] = 0.0   # failed to deploy, still attached: folded the whole way
        add(f"{src} nose not deployed", src, S=S)
    S = roll.S.copy()
    S[left, ix.SP_ACTIVE] = 0.0
    S[left, ix.SP_ATTACHED] = 0.0   # severed: gone with its mass
    add("roll left severed", "roll", S=S)
    S = roll.S.copy()
    S[nose, ix.SP_TIRE] = 0.0       # on its rim
    add("roll nose tire lost", "roll", S=S)
    S = rest.S.copy()
    x = rest.x.copy()
    off = ix.N_BODY_STATES + ix.STRUT_STATES * right
    S[right, ix.SP_JAMMED] = 1.0   # jammed where it is: held at its stops, both at that length
    S[right, ix.SP_LJAM] = x[off + ix.S_L]
    x[off + ix.S_LD] = 0.0
    add("rest right oleo jammed", "rest", x=x, S=S)
    S = roll.S.copy()
    S[right, ix.SP_BRAKE_JAM] = 1.0   # a locked wheel: sliding
    add("roll right brake jammed", "roll", S=S)
    U = roll.U.copy()
    U[ix.IN_STEERING] = 0.7
    U[ix.IN_BRAKE_L] = 0.9
    add("roll steering and left brake", "roll", U=U)
    S = roll.S.copy()
    S[nose, ix.SP_SHIMMY_AMP] = 0.05
    S[nose, ix.SP_SHIMMY_OMEGA] = 50.0
    S[nose, ix.SP_SHIMMY_T0] = 0.0
    S[nose, ix.SP_SPIKE_AMP] = 0.1
    S[nose, ix.SP_SPIKE_T0] = 0.5
    S[nose, ix.SP_SPIKE_TAU] = 0.3
    S[nose, ix.SP_SIDE_FORCE] = 2000.0
    add("roll nose shimmy and blowout", "roll", S=S)
    return out


def _single(state):
    _name, x, t, B, S, P, U = state
    ns = S.shape[0]
    dx = np.full_like(x, np.nan)
    dS = np.full((ns, ix.N_STRUT_DIAG), np.nan)
    dG = np.full(ix.N_GLOBAL_DIAG, np.nan)
    flags = np.full(ns + P.shape[0], -7, dtype=np.int64)
    thr = kernel.diagnostics(x, t, B, S, P, U, dx, dS, dG, flags)
    return dx, dS, dG, flags, int(thr)


def _block(states, diag, width=BLK):
    """The states as the lanes of one block (repeated to fill it), as ``_batch_block`` lays
    them out, evaluated on its first ``width`` lanes; returns the block's dX, dS, dG, flags and
    thr."""
    ns, npts = states[0][4].shape[0], states[0][5].shape[0]
    nx = states[0][1].shape[0]
    X = np.empty((nx, BLK))
    B = np.empty((ix.N_BODY_EXT, BLK))
    S = np.empty((ns, ix.N_STRUT_EXT, BLK))
    P = np.empty((npts, 3, BLK))
    U = np.empty((states[0][6].shape[0], BLK))
    T = np.empty(BLK)
    pmax = np.zeros((6, BLK))
    for k in range(BLK):
        _name, x, t, b, s, p, u = states[k % len(states)]
        X[:, k], T[k], B[:ix.N_BODY_PARAMS, k], S[:, :ix.N_STRUT_PARAMS, k] = x, t, b, s
        P[:, :, k], U[:, k] = p, u
        kernel.derive_params(B, S, k)
        kernel.point_extent(P, pmax, k)
    dX = np.full((nx, BLK), np.nan)
    dS = np.full((ns, ix.N_STRUT_DIAG, BLK), np.nan)
    dG = np.full((ix.N_GLOBAL_DIAG, BLK), np.nan)
    flags = np.full((ns + npts, BLK), -7, dtype=np.int64)
    thr = np.zeros(BLK, dtype=np.int64)
    W = np.zeros((kernel.N_W, BLK))
    f = {DIAG_ALL: kernel.eval_block, DIAG_STEP: kernel.eval_block_step, DIAG_NONE: kernel.eval_block_stage}[diag]
    f(X, T, 0.0, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, width)
    return dX, dS, dG, flags, thr


def _same_bits(a, b):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def test_the_states_take_the_branches_they_are_named_for():
    """A check on the test itself: the folded, severed, jammed and airborne states do what
    their names say in the single-aircraft derivative."""
    got = {s[0]: _single(s) for s in _states()}
    assert got["air"][3][:3].tolist() == [0, 0, 0]            # no weight on wheels in the air
    assert got["roll"][3][:3].tolist() == [1, 1, 1]
    up = got["roll gear at 0.4"][1]
    down = got["roll"][1]
    # a wheel folding up is higher than it is deployed (its hub height), and carries no force
    assert np.all(up[:, ix.D_HUB_H] > down[:, ix.D_HUB_H] + 0.05)
    assert np.all(up[:, ix.D_F_TIRE] == 0.0)
    nd = got["roll nose not deployed"][1]
    assert nd[0, ix.D_HUB_H] > up[0, ix.D_HUB_H] and nd[0, ix.D_F_TIRE] == 0.0
    sev = got["roll left severed"][1]
    assert sev[1, ix.D_F_TIRE] == 0.0 and sev[2, ix.D_F_TIRE] > 0.0
    jam = got["rest right oleo jammed"][1]
    assert jam[2, ix.D_LD] == 0.0 and jam[2, ix.D_LDD] == 0.0     # held at its stop
    locked = got["roll right brake jammed"][1]
    assert locked[2, ix.D_MU_X] == locked[2, ix.D_MU_Y]          # a locked wheel: mu_x at mu_kinetic
    assert got["roll nose shimmy and blowout"][1][0, ix.D_PSI_T] != 0.0


@MODES
def test_every_lane_of_a_block_is_the_aircraft_alone(diag):
    states = _states()
    dX, dS, dG, flags, thr = _block(states, diag)
    for k in range(BLK):
        name = states[k % len(states)][0]
        dx1, dS1, dG1, flags1, thr1 = _single(states[k % len(states)])
        assert _same_bits(dX[:, k], dx1), f"lane {k} ({name}): state derivative"
        assert _same_bits(dS[:, ix.D_WOW, k], dS1[:, ix.D_WOW]), f"lane {k} ({name}): weight on wheels"
        if diag == DIAG_ALL:
            assert _same_bits(dS[:, :, k], dS1), f"lane {k} ({name}): strut diagnostics"
            assert _same_bits(dG[:, k], dG1), f"lane {k} ({name}): global diagnostics"
        if diag == DIAG_STEP:
            assert _same_bits(dS[:, STEP_DIAG, k], dS1[:, STEP_DIAG]), f"lane {k} ({name}): the step's diagnostics"
            assert np.isnan(dS[:, OTHER_DIAG, k]).all() and np.isnan(dG[:, k]).all(), f"lane {k} ({name})"
        if diag != DIAG_NONE:
            assert flags[:, k].tolist() == flags1.tolist(), f"lane {k} ({name}): contact flags"
            assert thr[k] == thr1, f"lane {k} ({name}): threshold"


@MODES
def test_a_narrow_block_computes_its_own_lanes_and_touches_no_other(diag):
    """A block of fewer aircraft runs on fewer lanes (``kernel.block_width``): those lanes are
    the aircraft alone, bit for bit, and the lanes beyond its width keep what they held."""
    states = _states()
    width = kernel.block_width(len(states))
    assert len(states) <= width < BLK and width % kernel.LANE_GROUP == 0
    dX, dS, dG, flags, thr = _block(states, diag, width)
    for k in range(width):
        name = states[k % len(states)][0]
        dx1, dS1, _dG1, flags1, _thr1 = _single(states[k % len(states)])
        assert _same_bits(dX[:, k], dx1), f"lane {k} ({name}): state derivative"
        filled = STEP_DIAG if diag == DIAG_STEP else list(range(ix.N_STRUT_DIAG))
        if diag != DIAG_NONE:
            assert _same_bits(dS[:, filled, k], dS1[:, filled]), f"lane {k} ({name}): strut diagnostics"
            assert flags[:, k].tolist() == flags1.tolist(), f"lane {k} ({name}): contact flags"
    assert np.isnan(dX[:, width:]).all() and np.isnan(dS[:, :, width:]).all()
    assert np.isnan(dG[:, width:]).all() and (flags[:, width:] == -7).all()


def _five_strut_states():
    """(name, x, t, B, S, P, U) of an aircraft of five struts (the bizjet with a second nose wheel
    and a second pair of mains beside its own), rolling and at rest, and with the first extra
    strut's brake jammed: ``gear.struts_forces_at`` runs such an aircraft in chunks of STRUT_CHUNK
    struts (four, then one), where the tricycle's three struts are unrolled."""
    from sim_core.config import read_toml
    from sim_core.scenario import scenario_from_dict
    ac = read_toml(ROOT / "assets" / "aircraft" / "bizjet.toml")
    for src, name, dy in (("nose", "nose_b", 0.4), ("left", "left_b", -0.6)):
        strut = dict(ac["gear"][src])
        x, y, z = strut["attach_b_m"]
        strut["attach_b_m"] = [x, y + dy, z]
        ac["gear"][name] = strut
    out = []
    for scen_name, steps in (("half_thrust.toml", 1500), ("rest.toml", 500)):
        path = SCEN / scen_name
        scen = scenario_from_dict(read_toml(path), path, [], aircraft_dict=ac)
        sim = Simulation(scen)
        assert len(sim.strut_names) == 5
        sim.advance(steps)
        out.append((scen_name, sim.x.copy(), sim.t, sim.B.copy(), sim.S.copy(), sim.P.copy(), sim.U.copy()))
        S = sim.S.copy()
        S[3, ix.SP_BRAKE_JAM] = 1.0
        out.append((scen_name + " brake jammed", sim.x.copy(), sim.t, sim.B.copy(), S, sim.P.copy(),
                    sim.U.copy()))
    return out


@MODES
def test_an_aircraft_of_five_struts_is_the_same_in_a_block_and_alone(diag):
    """Any number of struts other than three takes ``gear.struts_forces_at``' chunked loop in the
    single-aircraft derivative; it too gives every lane of a block (``strut_core`` strut after
    strut) the bits of the aircraft alone."""
    states = _five_strut_states()
    for s in states:   # the struts carry load: the extra struts are not idle
        assert np.count_nonzero(_single(s)[1][:, ix.D_F_TIRE]) == 5, s[0]
    dX, dS, dG, flags, thr = _block(states, diag, kernel.block_width(len(states)))
    for k, state in enumerate(states):
        dx1, dS1, dG1, flags1, thr1 = _single(state)
        assert _same_bits(dX[:, k], dx1), f"lane {k} ({state[0]}): state derivative"
        if diag == DIAG_ALL:
            assert _same_bits(dS[:, :, k], dS1), f"lane {k} ({state[0]}): strut diagnostics"
            assert _same_bits(dG[:, k], dG1), f"lane {k} ({state[0]}): global diagnostics"
        if diag == DIAG_STEP:
            assert _same_bits(dS[:, STEP_DIAG, k], dS1[:, STEP_DIAG]), f"lane {k} ({state[0]}): the step's"
        if diag != DIAG_NONE:
            assert flags[:, k].tolist() == flags1.tolist(), f"lane {k} ({state[0]}): contact flags"


@pytest.mark.parametrize("which", ["tricycle", "five struts"])
def test_the_single_aircraft_first_stage_without_a_row_fills_what_the_step_reads(which):
    """``kernel.eval_one_step`` (``DIAG_STEP``: the first stage of a step that records no row, as
    ``run_aircraft`` takes it) gives the derivative, the contact flags, the threshold flag and the
    strut diagnostics the step reads with the bits of every-diagnostic ``diagnostics``, and
    writes no other diagnostic. With the tire's threshold force below a strut's load, the
    threshold flag is raised in both."""
    states = _states() if which == "tricycle" else _five_strut_states()
    low = []
    for name, x, t, B, S, P, U in states[:2]:
        S = S.copy()
        S[1, ix.SP_TH_TIRE] = 1.0   # 1 N: exceeded by a loaded strut, not by one in the air
        low.append((name + " low threshold", x, t, B, S, P, U))
    raised = 0
    for state in states + low:
        name, x, t, B, S, P, U = state
        dx1, dS1, _dG1, flags1, thr1 = _single(state)
        ns, npts = S.shape[0], P.shape[0]
        Bl, Sl = kernel.extended_params(B, S)
        Pl = np.ascontiguousarray(P).reshape((npts, 3, 1))
        pmax = np.zeros((6, 1))
        kernel.point_extent(Pl, pmax, 0)
        dx = np.full((x.size, 1), np.nan)
        dS = np.full((ns, ix.N_STRUT_DIAG, 1), np.nan)
        dG = np.full((ix.N_GLOBAL_DIAG, 1), np.nan)
        flags = np.full((ns + npts, 1), -7, dtype=np.int64)
        thr = kernel.eval_one_step(x.reshape((-1, 1)).copy(), t, Bl, Sl, Pl, U.reshape((-1, 1)).copy(), pmax, dx,
                                   dS, dG, flags)
        assert _same_bits(dx[:, 0], dx1), f"{name}: state derivative"
        assert _same_bits(dS[:, STEP_DIAG, 0], dS1[:, STEP_DIAG]), f"{name}: the step's diagnostics"
        assert np.isnan(dS[:, OTHER_DIAG, 0]).all() and np.isnan(dG).all(), f"{name}: wrote other diagnostics"
        assert flags[:, 0].tolist() == flags1.tolist(), f"{name}: contact flags"
        assert int(thr) == thr1, f"{name}: threshold"
        raised += thr1
    assert raised >= 1   # the low thresholds are exceeded: the flag is checked both ways


def test_the_single_derivative_refuses_arrays_it_would_misread():
    """``kernel.eval_one`` hands its arrays on by address (``eval_lane_at`` rebuilds their
    shapes): an array of another shape, or one that is not C-contiguous, is refused with an
    AssertionError instead of being read as other memory."""
    _name, x, t, B, S, P, U = _states()[0]
    ns, npts = S.shape[0], P.shape[0]
    Bl, Sl = kernel.extended_params(B, S)
    Pl = np.ascontiguousarray(P).reshape((npts, 3, 1))
    pmax = np.zeros((6, 1))
    kernel.point_extent(Pl, pmax, 0)

    def call(X=None, dS=None):
        dx = np.zeros((x.size, 1))
        dS = np.zeros((ns, ix.N_STRUT_DIAG, 1)) if dS is None else dS
        kernel.eval_one(x.reshape((-1, 1)).copy() if X is None else X, t, Bl, Sl, Pl, U.reshape((-1, 1)).copy(),
                        pmax, dx, dS, np.zeros((ix.N_GLOBAL_DIAG, 1)), np.zeros((ns + npts, 1), dtype=np.int64))
        return dx

    # the right arrays go through (``_single`` takes the same eval_one, so this checks the call, not
    # the derivative: the block comparisons above check that)
    assert _same_bits(call()[:, 0], _single(_states()[0])[0])
    with pytest.raises(AssertionError):
        call(dS=np.zeros((ns, ix.N_STRUT_DIAG - 1, 1)))
    wide = np.zeros((x.size, 2))
    wide[:, 0] = x
    with pytest.raises(AssertionError):
        call(X=wide[:, :1])   # the right shape, but every other value of the memory


def _isa_interval(alt_m):
    """The ISA table's interval that ``atmosphere.isa_density`` evaluates at ``alt_m``."""
    from sim_core.physics.atmosphere import ISA_LAST, isa_clamp, isa_position
    return min(ISA_LAST, max(0, int(isa_position(isa_clamp(alt_m)))))


@MODES
def test_lanes_in_one_band_of_altitude_and_the_flow_angles_special_cases_are_the_aircraft_alone(diag):
    """The block's density and flow angles (``kernel.block_angles``) take a loop that vectorises
    where they can: the density from one interval's polynomial where every lane's altitude lies
    in that interval of the ISA table, and ``angles_finish``'s usual path on every lane, its
    other branches by a call for the lanes that take them. A block of one aircraft at rest in
    one band of altitude, with lanes that have no airspeed at all, no aerodynamics, a sideways
    airflow only (alpha = atan2(0, 0)) and a stall blend so sharp that e1 and exp(2 m a0)
    overflow; then the same block with one lane 60 m higher (another interval), and with one
    NaN altitude: every lane is the aircraft alone, bit for bit."""
    rest = next(s for s in _states() if s[0] == "rest")
    name, x, t, B, S, P, U = rest
    lanes = [rest]
    for dz in (0.4, -0.6, 0.9):   # heights within the interval of the state's altitude
        xz = x.copy()
        xz[ix.X_D] += dz
        lanes.append((f"dz {dz}", xz, t, B, S, P, U))
    still = x.copy()
    still[ix.U:ix.W + 1] = 0.0   # no wind in rest.toml: no airspeed at all
    side = x.copy()
    side[ix.U], side[ix.V], side[ix.W] = 0.0, 2.0, 0.0
    no_aero = B.copy()
    no_aero[ix.B_HAS_AERO] = 0.0
    sharp = B.copy()
    sharp[ix.B_STALL_BLEND] = 1e-4
    lanes += [("still", still, t, B, S, P, U), ("sideways", side, t, B, S, P, U),
              ("no aero", x, t, no_aero, S, P, U), ("sharp blend", x, t, sharp, S, P, U)]
    assert len({_isa_interval(b[ix.B_RWY_ELEV] - xx[ix.X_D]) for _n, xx, _t, b, *_ in lanes}) == 1
    high = x.copy()
    high[ix.X_D] -= 60.0
    nan_alt = x.copy()
    nan_alt[ix.X_D] = np.nan
    for block in (lanes, lanes[:5] + [("60 m up", high, t, B, S, P, U)] + lanes[5:],
                  lanes + [("NaN altitude", nan_alt, t, B, S, P, U)]):
        dX, dS, dG, flags, thr = _block(block, diag)
        for k in range(BLK):
            want_dx, want_dS, want_dG, want_flags, want_thr = _single(block[k % len(block)])
            label = block[k % len(block)][0]
            assert _same_bits(dX[:, k], want_dx), label
            if diag != DIAG_NONE:
                assert np.array_equal(flags[:, k], want_flags), label
                assert thr[k] == want_thr, label
            if diag == DIAG_ALL:
                assert _same_bits(dS[:, :, k], want_dS), label
                assert _same_bits(dG[:, k], want_dG), label
