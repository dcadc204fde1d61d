"""Torque and drag (issue 10): FE and soft-string hook loads and torques against exact answers.

Closed forms used (buoyed weight per length ``w = (rho_s - rho_f) g A`` for mud inside and
outside, the buoyancy-factor method):

- vertical well: every operation off bottom hangs the buoyed weight ``w L``, torque 0;
- straight tangent at inclination ``I``: normal force per length ``w sin I``, hence hook load
  ``w L (cos I - c_a mu sin I)`` and torque ``c_t mu w L sin I r`` with ``(c_a, c_t)`` the unit
  sliding direction (``c_a = -1`` pick-up, ``+1`` slack-off);
- weightless arc of angle ``theta`` in tension: capstan ``F_top / F_bit = exp(+- mu theta)``.

Tolerances are stated at each test from the discretisation or the model's own approximations
(the FE's regularised stops and its top clamp), never from the code's output.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest

from drillstring.model.case_load import case_from_dict, load_case
from drillstring.model.contact import ContactLaw, friction_direction, static_contact
from drillstring.model.elements import section_properties
from drillstring.model.softstring import SoftString, soft_string
from drillstring.model.static import solve_static, static_problem
from drillstring.model import tnd

RHO_S, RHO_F, G = 7860.0, 1200.0, 9.81
OD, ID, HOLE = 0.127, 0.108, 0.216
A = math.pi / 4 * (OD**2 - ID**2)
W = (RHO_S - RHO_F) * G * A  # buoyed weight per length [N/m]


def pipe_case(inc_deg: float, length: float = 1000.0, h: float = 5.0, display=None, **loads) -> object:
    """A plain pipe (no tool joints) in a straight well at ``inc_deg``, mud inside and outside."""
    return case_from_dict({**({"display": display} if display else {}),
        "name": f"tangent-{inc_deg:g}",
        "well": {"survey": {"md": [0.0, length], "inc": [inc_deg, inc_deg], "azi": [30.0, 30.0], "angle_unit": "deg"},
                 "sections": [{"kind": "open_hole", "bottom_md": length, "inner_diameter": HOLE}]},
        "string": [{"kind": "pipe", "length": length, "outer_diameter": OD, "inner_diameter": ID}],
        "material": {"rho": RHO_S, "E": 2.1e11, "nu": 0.3},
        "fluid": {"density": RHO_F},
        "loads": {"gravity": G, "rpm": 120.0, **loads},
        "mesh": {"max_element_length": h},
    })


def closed_tangent(inc, L, mu, motion, r=OD / 2, rolled=False):
    """Hook load and surface torque on a straight tangent. ``rolled``: the string of the FE model
    turning on the wall climbs it until the wall force balances the lateral weight with its
    circumferential friction, ``N^2 + (c_t mu N)^2 = (w sin I)^2``; the soft string takes
    ``N = w sin I`` (Johancsik: lateral equilibrium of the friction ignored)."""
    c_a, c_t = tnd.sliding_direction(motion, r)
    s, c = math.sin(inc), math.cos(inc)
    N = W * s / (math.sqrt(1.0 + (c_t * mu) ** 2) if rolled else 1.0)
    return W * L * c - motion.wob - c_a * mu * N * L, c_t * mu * N * L * r + motion.tob


# --------------------------------------------------------------------------- sliding direction
def test_friction_direction_is_the_unit_sliding_velocity_axial_and_circumferential():
    R = np.array([0.05, 0.1])
    c_t, c_a = friction_direction(1.0, 10.0, -0.3, R)
    v = np.hypot(0.3, 10.0 * R)
    assert np.allclose(c_t, 10.0 * R / v, rtol=1e-15) and np.allclose(c_a, -0.3 / v, rtol=1e-15)
    assert np.allclose(c_t**2 + c_a**2, 1.0, rtol=1e-15)
    assert friction_direction(0.0, 10.0, 0.3, R)[0].tolist() == [0.0, 0.0]  # friction off
    assert friction_direction(1.0, 10.0, 0.0, R)[0].tolist() == [1.0, 1.0]  # the paper's rotation only


def test_axial_friction_jacobian_matches_central_differences():
    law = ContactLaw(k_c=1e9, lam_k=7e9)
    rng = np.random.default_rng(3)
    u, v = rng.uniform(-0.02, 0.02, 30), rng.uniform(-0.02, 0.02, 30)
    keep = np.abs(np.hypot(u, v) - 0.01) > 1e-4  # away from the 4.5e-11 m wide stop transition
    u, v = u[keep], v[keep]
    args = (np.full(u.size, 0.01), np.full(u.size, 0.06), np.full(u.size, 0.3), law, 0.6, -0.8)
    c = static_contact(u, v, *args)
    assert np.allclose(c.F_z, 0.8 * 0.3 * c.f, rtol=1e-15)  # -c_a mu f
    h = 1e-8
    for k, (du, dv) in enumerate(((h, 0), (0, h))):
        num = (static_contact(u + du, v + dv, *args).F_z - static_contact(u - du, v - dv, *args).F_z) / (2 * h)
        assert np.max(np.abs(num - c.J_z[:, k])) < 1e-5 * (np.abs(c.J_z[:, k]).max() + 1.0)


# --------------------------------------------------------------------------- soft string, exact
@pytest.mark.parametrize("inc_deg", [0.0, 35.0, 90.0])
def test_soft_string_on_a_straight_well_gives_the_closed_form_for_every_operation(inc_deg):
    case = pipe_case(inc_deg, trip_rpm=30.0)
    inputs = tnd.TndInputs.from_case(case)
    r = tnd.soft_sweep(case, [400.0, 1000.0], friction=(0.25, 0.4), inputs=inputs)
    for i, op in enumerate(r.operations):
        m = tnd.operation_motion(op, inputs)
        for j, mu in enumerate(r.friction):
            for k, L in enumerate(r.depths):
                hook, torque = closed_tangent(math.radians(inc_deg), L, mu, m)
                assert r.hook_load[i, j, k] == pytest.approx(hook, rel=1e-11, abs=1e-6), (op, mu, L)
                assert r.surface_torque[i, j, k] == pytest.approx(torque, rel=1e-11, abs=1e-9), (op, mu, L)
    if inc_deg == 0.0:  # vertical: all operations off bottom hang the buoyed weight, no torque
        off = [r.operations.index(op) for op in ("trip-out", "trip-in", "rotate-off")]
        assert np.allclose(r.hook_load[off, :, -1], W * 1000.0, rtol=1e-12)
        assert np.all(r.surface_torque[off] == 0.0)


@pytest.mark.parametrize("n", [200, 2000])
def test_soft_string_weightless_arc_in_tension_gives_the_capstan_factor(n):
    theta, mu, R_b, F_bit, r = math.pi / 2, 0.3, 100.0, 1.0e5, 0.07
    phi = np.linspace(theta, 0.0, n + 1)  # inclination along the arc, bit (horizontal) first
    t = np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], axis=1)
    geo = SoftString(length=np.full(n, R_b * theta / n), t_lo=t[:-1], t_up=t[1:], w=np.zeros(n),
                     r=np.full(n, r), mu=np.full(n, mu))
    out, inn, rot = (soft_string(geo, F_bit, 0.0, c_a, c_t) for c_a, c_t in ((-1, 0), (1, 0), (0, 1)))
    # explicit march: (1 +- 2 mu sin(theta/2n))^n = exp(+- mu theta) (1 + O(mu^2 theta^2 / 2n))
    tol = (mu * theta) ** 2 / n
    assert out.hook_load / F_bit == pytest.approx(math.exp(mu * theta), rel=tol)
    assert inn.hook_load / F_bit == pytest.approx(math.exp(-mu * theta), rel=tol)
    # rotating: tension unchanged, torque mu F theta r (to the chord-angle 2 sin(d/2) vs d)
    assert rot.hook_load == pytest.approx(F_bit, rel=1e-14)
    assert rot.surface_torque == pytest.approx(mu * F_bit * theta * r, rel=(theta / n) ** 2)


# --------------------------------------------------------------------------- FE
def top_transition(inc_deg):
    """Length over which the clamped top (at the hole centre) lifts the pipe off the low side,
    ``l = (72 E I j0 / q)^(1/4)`` (heavy beam lifted by j0 at one end), and the lateral weight
    ``q l`` over it: the FE's top clamp carries part of it, which the soft string puts on the wall."""
    I = section_properties(np.array([OD / 2]), np.array([ID / 2]), np.array([0.3])).I[0]
    q = W * math.sin(math.radians(inc_deg))
    ell = (72 * 2.1e11 * I * (HOLE - OD) / 2 / q) ** 0.25
    return ell, q * ell


@pytest.mark.parametrize("inc_deg", [30.0, 70.0])
def test_fe_straight_tangent_agrees_with_closed_form_and_soft_string_to_the_top_transition(inc_deg):
    case = pipe_case(inc_deg, trip_rpm=30.0, wob="20 kN", tob="2 kN*m")
    inputs = tnd.TndInputs.from_case(case)
    L, mu = 1000.0, 0.3
    fe = tnd.fe_sweep(case, [L], friction=(mu,), inputs=inputs)
    soft = tnd.soft_sweep(case, [L], friction=(mu,), inputs=inputs)
    ell, lateral = top_transition(inc_deg)
    # The clamp carries at most the lateral weight over ~2 transition lengths: the hook load
    # differs from the closed form by at most mu (2 q l), the torque by mu (2 q l) r. Stops:
    # penetration N/k_c ~ 1 um, no effect on the force balance. (~0.3-0.5 % of the hook load.)
    # Rotating, the FE string rolls up the wall (closed_tangent(rolled=True)); the soft string
    # does not: there the two differ by the factor 1/sqrt(1 + (c_t mu)^2) on the friction.
    inc = math.radians(inc_deg)
    for i, op in enumerate(fe.operations):
        m = tnd.operation_motion(op, inputs)
        hook, torque = closed_tangent(inc, L, mu, m, rolled=True)
        assert abs(fe.hook_load[i, 0, 0] - hook) <= mu * 2 * lateral, op
        assert abs(fe.surface_torque[i, 0, 0] - torque) <= mu * 2 * lateral * OD / 2, op
        c_a, c_t = tnd.sliding_direction(m, OD / 2)
        hook_soft, torque_soft = closed_tangent(inc, L, mu, m)
        assert soft.hook_load[i, 0, 0] == pytest.approx(hook_soft, rel=1e-12), op
        roll = 1.0 / math.sqrt(1.0 + (c_t * mu) ** 2)
        friction_fe, friction_soft = fe.hook_load[i, 0, 0] - W * L * math.cos(inc) + m.wob, hook_soft - W * L * math.cos(inc) + m.wob
        assert abs(friction_fe - roll * friction_soft) <= mu * 2 * lateral, op


def test_fe_vertical_well_every_operation_hangs_the_buoyed_weight_without_torque():
    case = pipe_case(0.0, length=600.0)
    inputs = tnd.TndInputs.from_case(case)
    fe = tnd.fe_sweep(case, [600.0], operations=("trip-out", "trip-in", "rotate-off"), friction=(0.3,), inputs=inputs)
    # a centred string touches nothing, and a stop off the wall exerts no force (model.contact:
    # eq. 2 without its off-contact pull, < 1e-20 N at 4.5 cm): the hook carries the buoyed weight
    # to the round-off of the axial sum over 120 elements, and there is no torque
    assert np.allclose(fe.hook_load[:, 0, 0], W * 600.0, rtol=1e-12, atol=0)
    assert np.all(np.abs(fe.surface_torque) <= 1e-12 * W * 600.0 * OD)


def test_fe_weightless_bend_in_tension_gives_the_capstan_factor():
    """A flexible tube pulled round a 90 deg arc (R 100 m, from vertical at the top to horizontal
    at the bit) with no weight: FE hook load over bit pull against exp(+- mu theta).

    Tolerance: the FE puts each node's friction along the axis of the element above it, not
    along the wall, so each node passes ``F (cos d + mu sin d)`` instead of ``F (1 + mu d)``
    for a kink ``d = h / R``: a relative ``d^2 / 2`` per node, ``theta d / 2`` over the arc;
    the top clamp (at the hole centre) carries the wall force over ``sqrt(E I / F)`` = 0.6 m.
    Held to ``2 theta d`` (1.6 %)."""
    R_b, theta, F, mu, h = 100.0, math.pi / 2, 1.0e5, 0.3, 0.5
    arc = R_b * theta
    case = case_from_dict({
        "name": "bend",
        "well": {"survey": {"md": [0.0, arc], "inc": [0.0, 90.0], "azi": [0.0, 0.0], "angle_unit": "deg"},
                 "sections": [{"kind": "open_hole", "bottom_md": arc, "inner_diameter": 0.07}]},
        "string": [{"kind": "pipe", "length": arc, "outer_diameter": 0.05, "inner_diameter": 0.04}],
        "material": {"rho": 7860.0, "E": 2.1e11, "nu": 0.3},
        "loads": {"gravity": 0.0},
        "mesh": {"max_element_length": h},
    })
    dm = tnd.depth_model(case, arc, tnd.build_trajectory(case))
    mesh = tnd.with_friction(dm.mesh, mu)
    law = tnd.contact_law(case)
    tol = 2 * theta * h / R_b
    for v, factor in ((-0.3, math.exp(mu * theta)), (0.3, math.exp(-mu * theta))):
        p = static_problem(mesh, dm.K_a, dm.free, dm.fixed, law, g=0.0, wob=-F, tob=0.0, Omega=0.0, trip_speed=v)
        assert solve_static(p).hook_load / F == pytest.approx(factor, rel=tol), v


def test_fe_surface_torque_is_tob_plus_wall_friction_torques_in_every_operation():
    """Moment balance about the string axis on paper-3d (bit at 1300 m): surface torque = TOB + sum of the wall
    friction torques the FE state reports, within 1 % (of that sum; operations without rotation:
    within 1 % of the torque the same contacts would carry rotating, mu sum |f| R_e)."""
    case = load_case("paper-3d")
    inputs = tnd.TndInputs.from_case(case)
    dm = tnd.depth_model(case, 1300.0, tnd.build_trajectory(case))  # bit past the build and turn
    bad = []
    for op in tnd.OPERATIONS:
        st = tnd.fe_state(dm, op, inputs, 0.3)
        m = tnd.operation_motion(op, inputs)
        expected = m.tob - st.friction_torque.sum()
        scale = max(abs(expected), 0.3 * np.sum(np.abs(st.normal_force) * dm.mesh.contact_radius))
        if abs(st.surface_torque - expected) > 0.01 * scale:
            bad.append(f"{op}: surface {st.surface_torque:.4g} N m, TOB + friction {expected:.4g} N m")
    assert not bad, "; ".join(bad)


# --------------------------------------------------------------------------- depths and inputs
def test_string_at_depth_keeps_the_bha_and_cuts_pipe_from_the_top():
    case = load_case("paper-3d")
    for d in (100.5, 104.0, 555.55, 1999.9):
        sub = tnd.string_at_depth(case, d)
        assert sub.string_length == pytest.approx(d, abs=1e-9)
        assert sub.string[:5] == case.string[:5]  # bit, stabilisers, collars unchanged
    assert tnd.bha_length(case) == pytest.approx(100.5, abs=1e-12)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "drillstring.cli", "tnd", *args], capture_output=True, text=True)


@pytest.mark.parametrize("args, field", [
    (["--trip-speed", "-0.3 m/s"], "loads.trip_speed"),
    (["--friction", ","], "friction"),
    (["--friction", "0.2,-0.1"], "friction[1]"),
    (["--depths", "50:2000:5"], "depths"),
    (["--depths", "1000:2500:5"], "depths"),
    (["--operations", "trip-out,backream"], "operations"),
    (["--rpm", "0"], "loads.rpm"),
])
def test_bad_tnd_input_gives_one_line_error_and_exit_2(tmp_path, args, field):
    out = cli("paper-3d", "--out", str(tmp_path), "--model", "soft", "--no-plots", *args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr and field in lines[0], out.stderr
    assert not (tmp_path / "tnd.json").exists()


@pytest.mark.parametrize("key, value", [("trip_speed", "-1 m/s"), ("trip_speed", "1 kN"), ("rop", 0.0),
                                        ("trip_rpm", -5.0)])
def test_bad_tnd_loads_in_the_case_file_name_the_key(key, value):
    with pytest.raises(ValueError, match=f"loads.{key}"):
        pipe_case(30.0, **{key: value})


def test_tnd_writes_the_documented_json_csv_and_plots_with_measured_points(tmp_path):
    meas = tmp_path / "measured.csv"
    meas.write_text("md[ft],hook_load[klbf]\n3000,45\n6000,70\n")
    out = cli("paper-3d", "--out", str(tmp_path), "--model", "soft", "--depths", "200:2000:4",
              "--friction", "0.2,0.3", "--measured", str(meas))
    assert out.returncode == 0, out.stderr
    import json

    data = json.loads((tmp_path / "tnd.json").read_text())
    assert data["depths_md"] == pytest.approx([200, 800, 1400, 2000])
    assert data["operations"] == list(tnd.OPERATIONS) and data["friction"] == [0.2, 0.3]
    hl = data["hook_load"]["soft"]
    assert set(hl) == set(tnd.OPERATIONS) and np.shape(hl["trip-out"]) == (2, 4)
    assert np.shape(data["surface_torque"]["soft"]["drill"]) == (2, 4)
    prof = data["profiles"]["soft"]["drill"][1]
    assert set(prof) == set(__import__("drillstring.report.tnd_report", fromlist=["x"]).PROFILE_KEYS)
    assert data["measured"]["md"] == pytest.approx([3000 * 0.3048, 6000 * 0.3048])
    assert data["measured"]["hook_load"] == pytest.approx([45 * 4448.2216152605, 70 * 4448.2216152605])
    rows = (tmp_path / "tnd.csv").read_text().splitlines()
    assert len(rows) == 1 + 5 * 2 * 4
    for name in ("broomstick.png", "surface_torque.png", "profiles_soft_mu0.2.png", "profiles_soft_mu0.3.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_fe_sweep_in_two_processes_gives_the_same_states_as_in_one():
    case = pipe_case(45.0, length=600.0, h=10.0)
    one = tnd.fe_sweep(case, [300.0, 450.0, 600.0], ("trip-out", "rotate-off"), (0.3,))
    two = tnd.fe_sweep(case, [300.0, 450.0, 600.0], ("trip-out", "rotate-off"), (0.3,), jobs=2)
    assert np.allclose(two.hook_load, one.hook_load, rtol=1e-12, atol=0)
    assert np.allclose(two.surface_torque, one.surface_torque, rtol=1e-12, atol=1e-9)
    assert np.array_equal(two.profiles[("trip-out", 0)].tension, one.profiles[("trip-out", 0)].tension)


def test_display_units_are_checked_for_their_dimension():
    assert pipe_case(30.0, display={"force": "klbf", "torque": "kft.lbf"}).display.force == "klbf"
    with pytest.raises(ValueError, match="display.force"):
        pipe_case(30.0, display={"force": "m"})
    with pytest.raises(ValueError, match="display.torque"):
        pipe_case(30.0, display={"torque": "kN"})


def test_warm_started_fe_state_equals_the_cold_state():
    """A state started from the neighbouring friction factor's state (``fe_state`` with
    ``delta0``: Newton at the nominal stop stiffness from that start, K_GF of the start's own
    axial force) is the cold-start state (linear start, stiffness continuation): both converged
    to a relative step 1e-9 and a residual 1e-8 of the load scale on the same equilibrium, so they
    agree to that tolerance (held to 1e-8 of the largest displacement and of the hook load). On
    this straight tangent the string slides axially only, so the warm start converges at the
    nominal stiffness; the sweep with warm starts across depths (MD mapping) equals the cold sweep."""
    case = pipe_case(60.0, length=600.0, h=10.0)
    inputs = tnd.TndInputs.from_case(case)
    dm = tnd.depth_model(case, 600.0, tnd.build_trajectory(case))
    for op in ("trip-out", "trip-in", "slide"):
        cold = tnd.fe_state(dm, op, inputs, 0.3)
        start = tnd.fe_state(dm, op, inputs, 0.25).delta
        warm = tnd.fe_state(dm, op, inputs, 0.3, delta0=start, warm_iter=10)
        assert warm.history[0][4] == 1.0 and warm.iterations <= 10, op  # the warm path, not the fallback
        assert np.abs(warm.delta - cold.delta).max() <= 1e-8 * np.abs(cold.delta).max(), op
        assert warm.hook_load == pytest.approx(cold.hook_load, rel=1e-8), op
        assert warm.surface_torque == pytest.approx(cold.surface_torque, rel=1e-8, abs=1e-9), op
    depths = [400.0, 500.0, 600.0]
    cold_sweep = tnd.fe_sweep(case, depths, tnd.OPERATIONS, (0.3,), inputs=inputs)
    warm_sweep = tnd.fe_sweep(case, depths, tnd.OPERATIONS, (0.3,), inputs=inputs, warm_iter=10)
    assert warm_sweep.info["warm_starts_converged"] > 0
    assert np.allclose(warm_sweep.hook_load, cold_sweep.hook_load, rtol=1e-8, atol=0)
    assert np.allclose(warm_sweep.surface_torque, cold_sweep.surface_torque, rtol=1e-8,
                       atol=1e-8 * np.abs(cold_sweep.surface_torque).max())


def test_fe_state_that_locks_up_in_compression_stops_with_the_buckling_diagnosis():
    """paper-3d, bit at 2000 m, sliding (WOB, axial friction against the downward motion) at
    friction 0.3: the independent soft string needs a negative hook load (the string would have
    to be pushed from the top, the upper string in compression): there is no hanging
    equilibrium. The FE solve fails there, and it says why: compression above the closed-form
    critical load, with the MD span (``model.buckling.diagnose_failure``); the sweep can record
    the state as NaN with that reason instead."""
    case = load_case("paper-3d")
    soft = tnd.soft_sweep(case, [2000.0], ("slide",), (0.3,))
    assert soft.hook_load[0, 0, 0] < 0.0
    fe = tnd.fe_sweep(case, [2000.0], ("slide",), (0.3,), buckled="record")  # only a BucklingError is recorded
    assert np.isnan(fe.hook_load[0, 0, 0]) and np.isnan(fe.surface_torque[0, 0, 0])
    (depth, op, mu, reason), = fe.info["no_equilibrium"]
    assert (depth, op, mu) == (2000.0, "slide", 0.3)
    assert re.search(r"buckling: compression [\d.]+ kN > (helical|Dawson-Paslay|vertical heavy-string) critical "
                     r"[\d.]+ kN at MD [\d.]+-[\d.]+ m", reason), reason


LOCKUP = r"buckling: compression [\d.]+ kN > (helical|Dawson-Paslay|vertical heavy-string) critical [\d.]+ kN at MD"


def test_tnd_stops_at_a_state_without_equilibrium_by_default_with_the_diagnosis_and_exit_1(tmp_path):
    """paper-3d sliding at 2000 m with friction 0.3 locks up (the soft string needs a negative
    hook load there, test above): the command names the state and the buckling cause in one line,
    exit code 1, and writes no result."""
    out = cli("paper-3d", "--out", str(tmp_path), "--model", "fe", "--depths", "2000", "--operations", "slide",
              "--friction", "0.3", "--no-plots")
    assert out.returncode == 1, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert "bit depth 2000 m, slide, friction 0.3" in lines[0] and re.search(LOCKUP, lines[0]), lines[0]
    assert not (tmp_path / "tnd.json").exists()


def test_tnd_no_equilibrium_record_writes_null_with_the_reason_and_keeps_the_other_states(tmp_path):
    """``--no-equilibrium record``: the lock-up state of the test above is null in ``tnd.json``
    (NaN in ``tnd.csv``) with its depth, operation, friction factor and buckling reason in
    ``no_equilibrium``, and the console says so; the pick-up of the same depth still solves and
    is the FE's own state (positive, within 1.5 % of the independent soft string, the agreement
    that docs/tnd.md reports for pick-up at this depth); the plots are drawn with the gap marked."""
    import json

    out = cli("paper-3d", "--out", str(tmp_path), "--model", "both", "--depths", "2000", "--operations",
              "trip-out,slide", "--friction", "0.3", "--no-equilibrium", "record")
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "tnd.json").read_text())  # strict JSON: no NaN tokens
    fe, soft = data["hook_load"]["fe"], data["hook_load"]["soft"]
    assert fe["slide"] == [[None]] and data["surface_torque"]["fe"]["slide"] == [[None]]
    assert soft["slide"][0][0] < 0.0  # the soft string's lock-up: the top would have to push
    assert fe["trip-out"][0][0] == pytest.approx(soft["trip-out"][0][0], rel=0.015)
    (rec,) = data["no_equilibrium"]["fe"]
    assert (rec["depth_md"], rec["operation"], rec["friction"]) == (2000.0, "slide", 0.3)
    assert re.search(LOCKUP, rec["reason"]), rec["reason"]
    assert data["no_equilibrium"]["soft"] == []
    assert data["profiles"]["fe"]["slide"] == [None] and data["profiles"]["fe"]["trip-out"][0]["md"]
    rows = [r.split(",") for r in (tmp_path / "tnd.csv").read_text().splitlines()[1:]]
    assert [r[4] for r in rows if r[0] == "fe" and r[1] == "slide"] == ["nan"]
    assert "1 states with no equilibrium" in out.stdout and "slide, friction 0.3" in out.stdout, out.stdout
    for name in ("broomstick.png", "surface_torque.png", "profiles_fe_mu0.3.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def _plain_state(dm, op, inputs, mu):
    """The state solved as ``model.static`` does for any case: the problem built afresh (its
    stiffness assembled, its own axial-stiffening map), no stall test."""
    m = tnd.operation_motion(op, inputs)
    p = static_problem(tnd.with_friction(dm.mesh, mu), None, dm.free, dm.fixed, tnd.contact_law(dm.case),
                       g=inputs.gravity, wob=m.wob, tob=m.tob, Omega=m.Omega, trip_speed=m.axial,
                       reading=dm.case.static.torque, stiffening=dm.case.static.stiffening)
    return p, solve_static(p)


def _stage_runs(history):
    """The continuation stages of a solve in order: ``[(stop-stiffness fraction, iterations)]``."""
    runs = []
    for h in history:
        if runs and runs[-1][0] == h[4]:
            runs[-1][1] += 1
        else:
            runs.append([h[4], 1])
    return runs


def test_fe_state_with_shared_depth_matrices_and_stall_test_is_the_plain_static_state(monkeypatch):
    """``fe_state`` solves with the depth's shared stiffness and axial-stiffening map and the
    lock-up stall test (``tnd.lockup_stalled``); the plain solve builds everything afresh. A stage
    the stall test ends is one that fails anyway, and a failed stage's iterate is discarded, so
    the continuation is the same (the same stages in the same order, a stalled stage shorter) and
    so is the state, to the solver's tolerance (relative step 1e-9: held to 1e-8 of the largest
    displacement; residual 1e-8 of the load scale: hook load to 1e-8 of |F_s|). paper-3d sliding
    at friction 0.4 with the bit at 1302 m has two failed stages on its way (the stall test ends
    them) and converges, with the top pushing (a negative hook load); pick-up and drilling at
    2000 m converge without a failed stage."""
    case = load_case("paper-3d")
    inputs = tnd.TndInputs.from_case(case)
    traj = tnd.build_trajectory(case)
    depths = np.linspace(tnd.bha_length(case), case.string_length, 50)
    calls = []
    real = tnd.lockup_stalled

    def counting(g):
        test = real(g)

        def wrapped(p, delta, res):
            calls.append(test(p, delta, res))
            return calls[-1]
        return wrapped

    monkeypatch.setattr(tnd, "lockup_stalled", counting)
    for depth, op, mu in ((depths[31], "slide", 0.4), (2000.0, "trip-out", 0.3), (2000.0, "drill", 0.3)):
        dm = tnd.depth_model(case, depth, traj)
        n0 = len(calls)
        st = tnd.fe_state(dm, op, inputs, mu)
        p, plain = _plain_state(dm, op, inputs, mu)
        runs, plain_runs = _stage_runs(st.history), _stage_runs(plain.history)
        assert [r[0] for r in runs] == [r[0] for r in plain_runs], (depth, op)
        assert all(a[1] <= b[1] for a, b in zip(runs, plain_runs)), (depth, op)
        if op == "slide":
            assert any(calls[n0:]) and plain.hook_load < 0.0 and st.iterations < plain.iterations
        else:
            assert st.iterations == plain.iterations
        assert np.abs(st.delta - plain.delta).max() <= 1e-8 * np.abs(plain.delta).max(), (depth, op)
        assert abs(st.hook_load - plain.hook_load) <= 1e-8 * float(np.linalg.norm(p.F_s)), (depth, op)
        assert abs(st.surface_torque - plain.surface_torque) <= 1e-8 * max(abs(plain.surface_torque), 1.0), (depth, op)
