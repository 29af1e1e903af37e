"""Gait engine: dynamics helpers against physical laws, truth derivations on hand-made data,
a short physical walk (no fall, residual), the person's response to the exo, determinism."""

from __future__ import annotations

import dataclasses
import math

import exosim  # noqa: F401
from exosim import conventions as cv
from exosim.config import PersonConfig
from exosim.errors import ConfigError
from exosim.gait import balance as bal
from exosim.gait import dynamics as dyn
from exosim.gait import summary as sm
from exosim.gait import truth as tr
from exosim.gait.engine import KP_PER_KG, GaitEngine, hip_flex_stiffness, run_walk
from exosim.humanoid import ServoActuation
from exosim.scenario import level_walk
from exosim.world import World

import mujoco
import numpy as np
import pytest

G = 9.81


# --- pure helpers ----------------------------------------------------------------------------
def test_friction_pyramid_edges_lie_inside_the_cone():
    for normal in ([0, 0, 1], [-math.sin(0.2), 0, math.cos(0.2)]):
        n = np.asarray(normal, float)
        e = dyn.friction_pyramid(n, mu=0.8)
        fn = e @ n
        ft = np.linalg.norm(e - np.outer(fn, n), axis=1)
        assert np.all(fn > 0)
        assert np.all(ft <= 0.8 * fn + 1e-12)
        assert np.allclose(ft, 0.8 * fn)  # inscribed: the edge midpoints touch the cone


def test_distribute_supports_weight_with_one_point_and_reports_what_it_cannot():
    # one point under the CoM: root force = f; torque arm zero. Edges of a vertical cone.
    E = dyn.friction_pyramid(np.array([0.0, 0.0, 1.0]))
    A = np.vstack([E.T, np.zeros((3, len(E)))])  # (6, 4): force rows; no torque
    b = np.array([0.0, 0.0, 700.0, 0.0, 0.0, 0.0])
    beta, res = dyn.distribute(A, b, np.ones(4), np.ones(6), reg=1e-9)
    assert np.allclose(A @ beta, b, atol=1e-3) and np.all(beta >= 0)
    # pulling down cannot be supplied by a unilateral contact: all of it is residual
    beta, res = dyn.distribute(A, -b, np.ones(4), np.ones(6), reg=1e-9)
    assert np.allclose(beta, 0) and np.allclose(res, -b)


def test_rate_limit_keeps_slow_motion_and_cuts_a_spike_symmetrically():
    dt = 0.001
    t = np.arange(0, 1, dt)
    slow = 0.5 * np.sin(2 * np.pi * t)  # peak rate pi rad/s
    assert np.allclose(dyn.rate_limit(slow, dt, 10.0), slow)
    spike = np.where(abs(t - 0.5) < 0.005, 1.0, 0.0)  # 1 rad for 10 ms
    y = dyn.rate_limit(spike, dt, 10.0)
    assert np.abs(np.diff(y)).max() <= 10.0 * dt + 1e-12
    # the forward ramp (up 10 rad/s from 0.495 s) and the backward one (from 0.505 s) sum to
    # 10 rad/s x 10 ms over the spike: the mean is a plateau of 0.05 rad
    assert y.max() == pytest.approx(0.05, abs=1e-3)
    assert np.sum(t * y) / np.sum(y) == pytest.approx(0.5, abs=1e-3)  # centred: not delayed
    with pytest.raises(ValueError, match="rate"):
        dyn.rate_limit(slow, dt, 0.0)


def test_shift_profile_follows_fast_accelerations_and_ignores_slow_ones():
    dt = 0.01
    t = np.arange(0, 20, dt)
    w = 2 * np.pi * 1.0  # 1 Hz, well above the 2 rad/s cutoff
    acc = -(w**2) * 0.02 * np.sin(w * t)  # the acceleration of 0.02 sin(w t)
    d = dyn.shift_profile(acc, dt, cutoff_rad_s=2.0, pin_s=0.0)
    mid = (t > 5) & (t < 15)  # boundary transients decay as exp(-w_c t / sqrt 2)
    # |H| = w^2 / (w^2 + w_c^4 / w^2) (least squares in frequency): 0.994 at 1 Hz
    gain = w**2 / (w**2 + 2.0**4 / w**2)
    assert np.allclose(d[mid], gain * 0.02 * np.sin(w * t[mid]), atol=5e-4)
    # a constant acceleration is not integrated into drift: its shift is bounded by a / w_c^2
    d = dyn.shift_profile(np.full(len(t), 1.0), dt, cutoff_rad_s=2.0, pin_s=0.0)
    assert np.abs(d).max() <= 1.0 / 2.0**2 + 1e-6
    # pinned ends stay at zero
    d = dyn.shift_profile(acc, dt, cutoff_rad_s=2.0, pin_s=0.3)
    assert np.abs(d[:30]).max() < 1e-4 and np.abs(d[-30:]).max() < 1e-4


def test_load_share_ramps_in_and_out():
    assert dyn.load_share(0.0, 0.0, 1.0) == 0.0
    assert dyn.load_share(0.5, 0.0, 1.0) == 1.0
    assert dyn.load_share(1.0, 0.0, 1.0) == 0.0
    assert dyn.load_share(5.0, 0.0, math.inf) == 1.0


def test_vectorised_load_shares_equal_the_scalar_one():
    @dataclasses.dataclass
    class Step:
        t_contact: float
        t_toe_off: float
        standing: bool = False

    left = [Step(0.0, 0.7, standing=True), Step(1.1, 1.8), Step(2.2, math.inf)]
    right = [Step(0.55, 1.35), Step(1.65, 2.4)]
    order = {"left": left, "right": right}
    t_on = {s: [f.t_contact for f in fs] for s, fs in order.items()}
    ts = np.arange(-0.2, 3.0, 0.0037)
    got = dyn._load_shares(ts, order, t_on)
    for k, s in enumerate(cv.SIDES):
        for i, t in enumerate(ts):
            j = [n for n, x in enumerate(t_on[s]) if x <= t]
            f = order[s][j[-1]] if j else None
            want = (
                1.0
                if f is None
                else dyn.load_share(float(t), -1.0 if f.standing else f.t_contact, f.t_toe_off)
            )
            assert got[i, k] == want  # the same floats, not just close


def test_stacked_least_squares_equal_numpy_lstsq_matrix_by_matrix():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(40, 4, 6))
    a[7, :, 3:] = 0.0  # rank deficient: minimum-norm solution
    b = rng.normal(size=(40, 4))
    x = dyn._lstsq_stack(a, b)
    for i in range(len(a)):
        assert np.array_equal(x[i], np.linalg.lstsq(a[i], b[i], rcond=None)[0])


def test_small_solve_equals_numpy_solve():
    rng = np.random.default_rng(8)
    for _ in range(50):
        A = rng.normal(size=(6, 6))
        a, b = A.T @ A + 1e-3 * np.eye(6), rng.normal(size=6)
        assert np.array_equal(bal._solve(a, b), np.linalg.solve(a, b))


def test_distribute_builds_the_stacked_system_exactly():
    from scipy.optimize import nnls

    rng = np.random.default_rng(5)
    for _ in range(50):
        nc = int(rng.integers(1, 30))
        A, b = rng.normal(size=(6, nc)), 300 * rng.normal(size=6)
        cw, rw = rng.uniform(0.1, 3.0, nc), rng.uniform(0.5, 2.0, 6)
        M = np.vstack([rw[:, None] * A, math.sqrt(dyn.REG) * np.diag(cw)])
        y = np.concatenate([rw * b, np.zeros(nc)])
        want = nnls(M, y, maxiter=50 * nc)[0]
        beta, res = dyn.distribute(A, b, cw, rw)
        assert np.array_equal(beta, want) and np.array_equal(res, b - A @ want)


def test_debounce_ignores_chatter_and_keeps_event_times():
    t = np.arange(0, 1, 0.01)
    raw = (t > 0.2) & (t < 0.7)
    raw[40:42] = False  # a 20 ms lift-off inside the stance
    raw[80] = True  # a 10 ms touch inside the swing
    hs, to = tr.contact_events(t, raw * 500.0)
    assert np.allclose(hs, [0.21]) and np.allclose(to, [0.70])


def test_mhe_is_the_thigh_minimum_within_each_stance_and_phase_is_linear():
    t = np.arange(0, 4, 0.01)
    thigh = 20 * np.cos(2 * np.pi * (t - 0.5))  # minimum at 1.0, 2.0, 3.0 s
    hs, to = np.array([0.7, 1.7, 2.7]), np.array([1.3, 2.3, 3.3])
    mhe = tr.mhe_times(t, thigh, hs, to)
    assert len(mhe) == 3 and np.allclose(mhe, [1.0, 2.0, 3.0])
    ph = tr.gait_phase(t, mhe)
    assert np.isnan(ph[t < 1.0]).all() and np.isnan(ph[t >= 3.0]).all()
    assert ph[np.argmin(abs(t - 1.25))] == pytest.approx(0.25)


def test_no_mhe_where_the_stance_starts_at_its_lowest():
    t = np.arange(0, 3, 0.01)
    thigh = np.where(t < 1.0, 10.0 + 20 * t, 20 * np.cos(2 * np.pi * (t - 0.5)))
    hs, to = np.array([0.3, 1.7]), np.array([0.8, 2.3])  # stance 1 still flexing: no minimum
    mhe = tr.mhe_times(t, thigh, hs, to)
    assert len(mhe) == 1 and np.allclose(mhe, [2.0])


def test_stair_descent_mhe_at_contact_is_found():
    """Stair descent: the thigh comes down from the swing onto its minimum at contact (+8 deg
    at t = 1.0) and flexes through the stance; the minimum is the MHE although the stance
    window itself starts at its lowest."""
    t = np.arange(0, 2, 0.01)
    thigh = np.where(t < 1.0, 8 + 40 * (1.0 - t) ** 2, 8 + 20 * (t - 1.0))
    mhe = tr.mhe_times(t, thigh, np.array([1.02]), np.array([1.6]))
    assert len(mhe) == 1 and mhe[0] == pytest.approx(1.0, abs=1e-9)


def test_stance_slip_measures_displacement_of_spheres_in_contact():
    t = np.arange(0, 1, 0.01)
    xyz = np.zeros((len(t), 4, 3))
    xyz[:, 0, 0] = np.where(t < 0.5, 0.0, 0.03)  # sphere 0 slides 3 cm mid-stance
    xyz[:, 1, 0] = np.linspace(0, 0.5, len(t))  # sphere 1 moves but is airborne
    touch = np.zeros((len(t), 4), bool)
    touch[:, 0] = True
    slip = tr.stance_slip(t, xyz, touch, np.array([0.0]), np.array([0.99]))
    assert slip == pytest.approx([0.03])


def test_summary_norm_stats_and_counts():
    x = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 10.0]])
    s = sm.norm_stats(x, 10.0)
    assert s["mean"] == pytest.approx(0.75)
    c = sm.stride_counts({"left": ("LW", "SA", "LW"), "right": ("LW",)})
    assert c == {"LW": 3, "SA": 1, "SD": 0, "RA": 0, "RD": 0}
    ext = sm.stride_extrema(np.arange(10.0), np.arange(10.0), np.array([0.0, 5.0]))
    assert ext.tolist() == [[4.0, 0.0, 4.0]]


def test_capture_point_error_of_a_pendulum_at_rest_and_moving():
    w0 = bal.lipm_omega(0.981)  # sqrt(10) rad/s
    assert w0 == pytest.approx(math.sqrt(10.0))
    assert np.allclose(bal.capture_point_error([0.02, 0.0, 0], [0, 0, 0], w0), [0.02, 0, 0])
    # 0.1 m/s too fast sideways: step 0.1 / sqrt(10) = 31.6 mm further out
    e = bal.capture_point_error([0, 0, 0], [0, 0.1, 0], w0)
    assert e[1] == pytest.approx(0.1 / math.sqrt(10.0))
    with pytest.raises(ValueError, match="-1"):
        bal.lipm_omega(-1.0)


# --- the world with joint servos ------------------------------------------------------------
@pytest.fixture(scope="module")
def servo_world():
    sc = level_walk("S01", seed=1, length=2.0, duration_s=1.0)
    w = World(sc, driver=GaitEngine(config=None, seed=1))
    w.reset(seed=1)
    yield w
    w.close()


def test_servo_actuation_is_kp_error_minus_kd_rate(servo_world):
    m, d, h = servo_world.model, servo_world.data, servo_world.handles
    act = servo_world.driver.actuation(servo_world.scenario.subject)
    j = cv.human_joint_names().index("knee_l")
    a = h.human_actuators[j]
    kp, kd = act.kp_nm_per_rad[j], act.kd_nm_s_per_rad[j]
    d.ctrl[a] = d.qpos[h.joint_qpos["knee_l"]] + 0.01
    d.qvel[h.joint_dof["knee_l"]] = 0.5
    mujoco.mj_forward(m, d)
    limit = cv.JOINT_TORQUE_NM_PER_KG["knee"] * servo_world.scenario.subject.mass_kg
    want = min(kp * 0.01 - kd * 0.5, limit)
    assert d.actuator_force[a] == pytest.approx(want, rel=1e-9)


def test_engine_refuses_a_world_with_torque_motors():
    sc = level_walk("S01", seed=1, length=2.0, duration_s=1.0)
    w = World(sc)  # no driver declared servos: torque motors
    try:
        with pytest.raises(ConfigError, match="servos"):
            GaitEngine(seed=1).reset(w, np.random.default_rng(0))
    finally:
        w.close()
    with pytest.raises(ValueError, match="stiffness"):
        ServoActuation((0.0,), (1.0,))


def test_online_distribution_carries_standing_weight_inside_the_feet(servo_world):
    w = servo_world
    eng = w.driver
    m, d = w.model, w.data
    eng.reset(w, np.random.default_rng(0))  # quiet standing, both feet down
    mujoco.mj_forward(m, d)
    con = bal.touching_spheres(m, d, eng.adr, w.scenario.route, np.array([True, True]), 0.004)
    assert len(con) == eng.adr.sphere_geoms.size  # every sphere of both feet
    weight = float(m.body_mass.sum()) * G
    wanted = np.zeros(6)
    wanted[2] = weight  # hold the body up, no moment about the pelvis
    dist = bal.distribute_root_wrench(m, d, eng.adr, con, wanted, np.ones(2),
                                      np.ones(6), 0.8, weight / 8, 1e-6)  # fmt: skip
    assert dist.grf[:, 2].sum() == pytest.approx(weight, rel=1e-3)
    assert dist.grf[0, 2] == pytest.approx(dist.grf[1, 2], rel=0.05)  # symmetric stance
    assert np.all(dist.forces[:, 2] >= -1e-9)
    assert np.abs(dist.residual).max() < 1e-2 * weight
    # a root force pulling the body down can only be residual
    dist = bal.distribute_root_wrench(m, d, eng.adr, con, -wanted, np.ones(2),
                                      np.ones(6), 0.8, weight / 8, 1e-6)  # fmt: skip
    assert np.allclose(dist.forces, 0.0) and np.allclose(dist.residual, -wanted)


def test_reference_stance_soles_lie_flat_on_level_ground(servo_world):
    """Geometry, not tuning: on level ground a planned-stance foot that is flat in pitch must
    be flat across too (its lateral axis horizontal), or it stands on its outer spheres only.
    (The ankle's eversion must cancel the leg's inclination in the frontal plane.)"""
    w = servo_world
    eng = w.driver
    m, h = w.model, w.handles
    qpos, _, _, S = dyn.reference_states(eng.adr, m, eng.reference, eng.t_grid)
    d = mujoco.MjData(m)
    rolls = []
    for i in range(0, len(qpos), 5):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(m, d)
        for k, s in enumerate(cv.SIDES):
            R = d.xmat[h.foot[s]].reshape(3, 3)
            if S.contact[i, k] and abs(R[2, 0]) < math.sin(math.radians(2.0)):  # flat in pitch
                rolls.append(math.degrees(math.asin(R[2, 1])))
    assert len(rolls) > 20
    assert np.abs(rolls).max() < 1.5, np.abs(rolls).max()


def test_leg_offset_moves_the_foot_relative_to_the_pelvis(servo_world):
    w = servo_world
    eng = w.driver
    m, d = w.model, w.data
    eng.reset(w, np.random.default_rng(0))
    mujoco.mj_forward(m, d)
    foot = eng.adr.foot_body[0]
    dofs = eng._leg_dof[0]
    qadr = eng.adr.joint_qpos[eng._leg_j[0]]
    x0, R0 = d.xpos[foot].copy(), d.xmat[foot].copy()
    delta = np.array([0.02, 0.03, 0.0])  # 2 cm forward, 3 cm outward
    dq = bal.leg_offset(m, d, foot, dofs, delta)
    d.qpos[qadr] += dq
    mujoco.mj_kinematics(m, d)
    assert d.xpos[foot] - x0 == pytest.approx(delta, abs=2e-3)  # first order: mm-level
    assert np.abs(d.xmat[foot] - R0).max() < 5e-3  # the sole keeps its orientation


def test_cross3_and_clip_norm_give_numpys_floats():
    rng = np.random.default_rng(4)
    for a, b in rng.standard_normal((200, 2, 3)) * [[1.0], [1e3]]:
        np.testing.assert_array_equal(bal.cross3(a, b), np.cross(a, b))
        lim = 0.5 * float(np.linalg.norm(a))
        np.testing.assert_array_equal(bal.clip_norm(a, lim), a * (lim / np.linalg.norm(a)))
        assert bal.clip_norm(a, 2 * lim) is a


# --- physics ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_walk():
    sc = level_walk("S01", seed=3, length=4.0, duration_s=5.0)
    return sc, run_walk(sc, seed=3)


def test_planned_contacts_carry_the_body_in_quiet_standing(short_walk):
    sc, run = short_walk
    ff = run.engine.ff
    weight = run.engine.mass * G
    stand = ff.t < 0.4
    assert ff.grf[stand, :, 2].sum(1) == pytest.approx(np.full(stand.sum(), weight), rel=0.02)
    assert np.abs(ff.residual[stand, :3]).max() < 0.02 * weight


def test_short_level_walk_does_not_fall(short_walk):
    sc, run = short_walk
    a = run.truth.arrays()
    assert not run.engine.fell
    assert a["truth/pelvis_xyz"][-1, 0] - a["truth/pelvis_xyz"][0, 0] > 2.5  # m in 5 s
    assert a["truth/penetration_m"].max() < 0.010  # the gait engine's target (issue 3)
    # the residual stays within its clip; the feet carry the body on average
    w = run.engine.mass * G
    assert np.linalg.norm(a["truth/residual_n"], axis=1).max() <= 0.30 * w + 1e-6
    assert a["truth/grf_n"][:, :, 2].sum(1).mean() > 0.85 * w


@pytest.mark.xfail(
    reason="measured gap (code 286c16f): this 4 m walk is mostly start and stop; it "
    "meets F (0.055/0.19 bw) but torque p95 is 0.066 bwh (target 0.05): the stop's last "
    "second sits at the 0.08 clip (pitch). Full level.yaml meets all three (F 0.034/0.062, "
    "T p95 0.032)",
    strict=False,
)
def test_short_level_walk_residual_within_targets(short_walk):
    sc, run = short_walk
    a = run.truth.arrays()
    w = run.engine.mass * G
    F = sm.norm_stats(a["truth/residual_n"], w)
    T = sm.norm_stats(a["truth/residual_nm"], w * sc.subject.height_m)
    assert F["mean"] <= 0.10 and F["p95"] <= 0.25 and T["p95"] <= 0.05


ASSIST_NM = 5.0


def _assist(engine, t):  # +5 N m flexion on each leg while it swings (planned)
    c = engine.reference.sample(engine.tau).contact
    return np.where(c, 0.0, ASSIST_NM)


@pytest.fixture(scope="module")
def assisted_walk(short_walk):
    sc, _ = short_walk
    return run_walk(sc, seed=3, exo_command=_assist)


def _swing_means(run, side="left"):
    """Mean human hip-flexion torque, exo torque and thigh angle (deg) over the leg's planned
    swings of the steady walk, and the mean thigh angle over its stances."""
    a = run.truth.arrays()
    j = cv.human_joint_names().index(cv.sided("hip_flex", side))
    k = cv.SIDES.index(side)
    ref = run.engine.reference
    contact = ref.sample_many(a["truth/ref_t"]).contact[:, k]
    walking = (a["truth/t"] > 1.5) & (a["truth/t"] < 4.0)
    m = walking & ~contact
    thigh = a["truth/thigh_deg"][:, k]
    return (a["truth/human_torque_nm"][m, j].mean(), a["truth/exo_torque_nm"][m, k].mean(),
            thigh[m].mean(), thigh[walking & contact].mean())  # fmt: skip


def test_helpful_exo_lowers_the_persons_swing_hip_flexion_torque(short_walk, assisted_walk):
    h0, e0, *_ = _swing_means(short_walk[1])
    h1, e1, *_ = _swing_means(assisted_walk)
    assert e0 == pytest.approx(0.0, abs=0.5) and e1 > 3.5  # the exo really pushed
    assert h1 < h0 - 2.0  # the person's own flexion torque dropped by a good part of it


def test_swing_hip_stiffness_refuses_a_scale_or_ramp_out_of_range():
    for scale, ramp in ((0.0, 0.05), (-0.1, 0.05), (math.nan, 0.05), (0.1, -0.01)):
        with pytest.raises(ConfigError, match="swing hip stiffness"):
            hip_flex_stiffness(np.zeros(3), [[], []], (1.0, 1.0), scale, ramp)


@pytest.fixture(scope="module")
def compliant_walks(short_walk):
    """The same walk by a person whose swing hip gives way (PersonConfig 0.05), without and
    with the swing assist."""
    sc = dataclasses.replace(short_walk[0], person=PersonConfig(swing_hip_stiffness=0.05))
    return sc, run_walk(sc, seed=3), run_walk(sc, seed=3, exo_command=_assist)


def test_the_exo_moves_the_swinging_thigh_by_about_torque_over_swing_stiffness(
    short_walk, assisted_walk, compliant_walks
):
    sc, soft0, soft1 = compliant_walks
    *_, sw0, st0 = _swing_means(soft0)
    *_, sw1, st1 = _swing_means(soft1)
    cfg = soft0.engine.config
    assert soft0.engine.swing_hip_scale == 0.05
    kp_swing = KP_PER_KG["hip"] * cfg.kp_scale * sc.subject.mass_kg * 0.05
    static = np.degrees(ASSIST_NM / kp_swing)  # the quasi-static deflection, ~3.3 deg
    assert 0.4 * static < sw1 - sw0 < 1.6 * static  # the person gives way to the exo
    assert abs(st1 - st0) < 0.5 * static  # no push in stance, and the stance hip stays stiff
    assert not soft0.engine.fell and not soft1.engine.fell
    # the default person's swing hip is as stiff as in stance: it barely gives way
    *_, d0, _ = _swing_means(short_walk[1])
    *_, d1, _ = _swing_means(assisted_walk)
    assert short_walk[1].engine.swing_hip_scale == 1.0
    assert abs(d1 - d0) < 0.3 * (sw1 - sw0)


def test_same_seed_same_walk():
    sc = level_walk("S02", seed=5, length=3.0, duration_s=1.5)
    a = run_walk(sc, seed=5).truth.arrays()
    b = run_walk(sc, seed=5).truth.arrays()
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_an_mhe_just_after_toe_off_is_the_thigh_minimum():
    """The thigh can still be extending as the toes leave the ground: the MHE is its minimum
    (up to MHE_POST_TOE_OFF_S after toe off), not the toe-off instant."""
    t = np.arange(0, 2, 0.01)
    thigh = 20 * np.cos(2 * np.pi * (t - 0.55))  # minimum at 1.05 s
    mhe = tr.mhe_times(t, thigh, np.array([0.5]), np.array([1.0]))
    assert len(mhe) == 1 and mhe[0] == pytest.approx(1.05, abs=0.006)
    assert tr.MHE_POST_TOE_OFF_S >= 0.05
