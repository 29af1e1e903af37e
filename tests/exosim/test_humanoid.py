"""The subject-scaled humanoid: sizes, masses, axes and signs, contacts, sensors' sites.

Expectations come from de Leva's table (typed in here by hand from gait.md), the sign table
of ``exosim.conventions`` (checked by moving one joint and watching where a body point goes)
and physics (standing on a floor, the feet carry the body weight).
"""

from __future__ import annotations

import math

import exosim  # noqa: F401  (selects the EGL backend)
from exosim import conventions as cv
from exosim.config import ExoConfig
from exosim.humanoid import (
    FOOT_CONTACTS,
    FOOT_SOLREF,
    FOOT_SOLREF_SERVO,
    ServoActuation,
    attach_to_arena,
    build_humanoid,
    build_subject_model,
    composite_inertia,
    qualified,
    segment_lengths,
    standing_pelvis_height,
)
from exosim.subjects import BUILTIN, custom_subject, get_subject

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

CONTACTS = FOOT_CONTACTS


def compile_root(root: mjcf.RootElement) -> tuple[mujoco.MjModel, mujoco.MjData, object]:
    physics = mjcf.Physics.from_mjcf_model(root)
    return physics.model.ptr, physics.data.ptr, physics  # keep physics alive with them


def posed(model, data, **joints_deg) -> mujoco.MjData:
    """Kinematics with the named hinge joints (qualified names as given) set, in degrees."""
    data.qpos[:] = model.qpos0
    for name, deg in joints_deg.items():
        data.qpos[model.joint(name).qposadr[0]] = math.radians(deg)
    mujoco.mj_kinematics(model, data)
    return data


@pytest.fixture(scope="module")
def s01():
    model, data, phys = compile_root(build_humanoid(get_subject("S01")))
    return model, data, phys


@pytest.mark.parametrize("sid", list(BUILTIN))
@pytest.mark.parametrize("with_exo", [False, True])
def test_every_subject_compiles_and_weighs_its_mass(sid, with_exo):
    subject = get_subject(sid)
    exo = ExoConfig() if with_exo else None
    model, _, _ = compile_root(build_subject_model(subject, exo))
    expected = subject.mass_kg + (3.0 if with_exo else 0.0)  # default exo: 1.8 + 2 x 0.6 kg
    total = model.body_subtreemass[0]
    assert abs(total - expected) / expected < 0.005


@pytest.mark.parametrize("sid", list(BUILTIN))
def test_segment_lengths_follow_the_fractions(sid):
    subject = get_subject(sid)
    h = subject.height_m
    model, data, _ = compile_root(build_humanoid(subject))
    mujoco.mj_kinematics(model, data)
    x = {model.body(i).name: data.xpos[i].copy() for i in range(model.nbody)}
    for s in ("l", "r"):
        hip, knee, ankle = x[f"thigh_{s}"], x[f"shank_{s}"], x[f"foot_{s}"]
        assert np.linalg.norm(knee - hip) == pytest.approx(0.245 * h, rel=1e-6)
        assert np.linalg.norm(ankle - knee) == pytest.approx(0.246 * h, rel=1e-6)
        assert ankle[2] == pytest.approx(0.039 * h, rel=1e-6)  # ankle above the sole
        assert np.linalg.norm(x[f"forearm_{s}"] - x[f"upper_arm_{s}"]) == pytest.approx(0.17 * h)
        # foot length: back of the heel spheres to the front of the toe spheres
        gx = [data.geom_xpos[model.geom(f"{c}_{s}").id][0] for c in CONTACTS]
        r = model.geom_size[model.geom(f"heel_med_{s}").id][0]
        assert (max(gx) + r) - (min(gx) - r) == pytest.approx(0.152 * h, rel=1e-6)
    assert x["thigh_l"][2] == pytest.approx(0.530 * h, rel=1e-6)  # hip centres, standing
    assert x["head"][2] - x["thigh_l"][2] == pytest.approx(0.30 * h, rel=1e-6)  # trunk
    assert x["pelvis"][2] == pytest.approx(standing_pelvis_height(subject))
    head = model.geom("head_geom").id
    assert data.geom_xpos[head][2] + model.geom_size[head][0] == pytest.approx(h)  # stature
    hip_gap = np.linalg.norm(x["thigh_l"] - x["thigh_r"])
    assert hip_gap == pytest.approx(segment_lengths(subject).hip_width)
    assert 0.13 < hip_gap < 0.20  # adult hip joint centre separation, m


# de Leva 1996 mass fractions (gait.md), by hand; the model normalises them to sum to 1.
DE_LEVA = {
    "male": dict(head=0.069, trunk=0.434, upper_arm=0.027, forearm=0.022, thigh=0.142,
                 shank=0.043, foot=0.014),
    "female": dict(head=0.067, trunk=0.426, upper_arm=0.026, forearm=0.020, thigh=0.148,
                   shank=0.048, foot=0.013),
}  # fmt: skip


@pytest.mark.parametrize("sid", ["S01", "S02"])  # a man and a woman
def test_segment_masses_follow_de_leva(sid):
    subject = get_subject(sid)
    model, _, _ = compile_root(build_humanoid(subject))
    frac = DE_LEVA[subject.sex]
    mass = {model.body(i).name: model.body_mass[i] / subject.mass_kg for i in range(model.nbody)}
    assert mass["pelvis"] + mass["torso"] == pytest.approx(frac["trunk"], rel=0.005)
    assert 0.2 < mass["pelvis"] / (mass["pelvis"] + mass["torso"]) < 0.35
    for seg in ("head",):
        assert mass[seg] == pytest.approx(frac[seg], rel=0.005)
    for seg in ("upper_arm", "forearm", "thigh", "shank", "foot"):
        for s in ("l", "r"):
            assert mass[f"{seg}_{s}"] == pytest.approx(frac[seg], rel=0.005)


def test_thigh_inertia_from_radius_of_gyration(s01):
    model, _, _ = s01
    # S01: 1.78 m, 70 kg, male. Thigh 0.142/0.999 of the mass, 0.245 H long, r_sag 0.329 L.
    m = 70 * 0.142 / 0.999
    length = 0.245 * 1.78
    thigh = model.body("thigh_l").id
    inertia = sorted(model.body_inertia[thigh])
    assert model.body_mass[thigh] == pytest.approx(m, rel=1e-6)
    assert inertia[-1] == pytest.approx(m * (0.329 * length) ** 2, rel=1e-6)
    assert inertia[0] == pytest.approx(m * (0.149 * length) ** 2, rel=1e-6)
    com_below_hip = -model.body_ipos[thigh][2]
    assert com_below_hip == pytest.approx(0.4095 * length, rel=1e-6)


def test_composite_inertia_of_two_point_masses():
    # two 1 kg points at x = +-1: CoM at 0, I = diag(0, 2, 2) about it
    mass, com, inertia = composite_inertia([(1, (1, 0, 0), (0, 0, 0)), (1, (-1, 0, 0), (0, 0, 0))])
    assert mass == 2
    np.testing.assert_allclose(com, 0, atol=1e-12)
    np.testing.assert_allclose(inertia, np.diag([0, 2, 2]), atol=1e-12)


def test_axes_and_ranges_are_the_conventions(s01):
    model, _, _ = s01
    for name in cv.human_joint_names():
        base, side = name, None
        if name[-2:] in ("_l", "_r"):
            base, side = name[:-2], "left" if name.endswith("_l") else "right"
        j = model.joint(name)
        np.testing.assert_allclose(j.axis, cv.axis(base, side), atol=1e-12)
        np.testing.assert_allclose(np.degrees(j.range), cv.JOINT_RANGE_DEG[base], atol=1e-9)
        assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
    assert model.joint(cv.ROOT).type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.jnt_bodyid[model.joint(cv.ROOT).id] == model.body(cv.PELVIS).id


@pytest.mark.parametrize("s", ["l", "r"])
def test_leg_signs(s01, s):
    model, data, _ = s01
    sign = 1.0 if s == "l" else -1.0  # +y is the person's left; the midline is y = 0
    rest = posed(model, data)
    knee0, ankle0 = rest.body(f"shank_{s}").xpos.copy(), rest.body(f"foot_{s}").xpos.copy()
    toe0 = rest.site(f"toe_{s}").xpos.copy()
    hip = rest.body(f"thigh_{s}").xpos.copy()

    d = posed(model, data, **{f"hip_flex_{s}": 20})
    assert d.body(f"shank_{s}").xpos[0] > knee0[0] + 0.1  # knee forward
    assert math.degrees(cv.thigh_angle(hip, d.body(f"shank_{s}").xpos)) == pytest.approx(20)
    d = posed(model, data, **{f"knee_{s}": 30})
    assert d.body(f"foot_{s}").xpos[0] < ankle0[0] - 0.1  # ankle back
    d = posed(model, data, **{f"ankle_flex_{s}": 15})
    assert d.site(f"toe_{s}").xpos[2] > toe0[2] + 0.03  # toes up
    d = posed(model, data, **{f"hip_add_{s}": 10})
    assert sign * d.body(f"foot_{s}").xpos[1] < sign * ankle0[1] - 0.05  # foot to the midline
    d = posed(model, data, **{f"hip_rot_{s}": 20})
    assert sign * d.site(f"toe_{s}").xpos[1] < sign * toe0[1] - 0.03  # toes to the midline


@pytest.mark.parametrize("s", ["l", "r"])
def test_ankle_inversion_sign(s01, s):
    model, data, _ = s01
    d = posed(model, data, **{f"ankle_inv_{s}": 15})
    med = d.geom_xpos[model.geom(f"toe_med_{s}").id][2]
    lat = d.geom_xpos[model.geom(f"toe_lat_{s}").id][2]
    assert med > lat + 0.01  # inversion: the sole turns toward the midline, medial edge up


@pytest.mark.parametrize("s", ["l", "r"])
def test_arm_signs(s01, s):
    model, data, _ = s01
    sign = 1.0 if s == "l" else -1.0
    rest = posed(model, data)
    elbow0 = rest.body(f"forearm_{s}").xpos.copy()
    hand0 = rest.xipos[model.body(f"forearm_{s}").id].copy()
    d = posed(model, data, **{f"shoulder_flex_{s}": 30})
    assert d.body(f"forearm_{s}").xpos[0] > elbow0[0] + 0.1  # arm swings forward
    d = posed(model, data, **{f"shoulder_abd_{s}": 30})
    assert sign * d.body(f"forearm_{s}").xpos[1] > sign * elbow0[1] + 0.1  # away from the body
    d = posed(model, data, **{f"elbow_{s}": 60})
    assert d.xipos[model.body(f"forearm_{s}").id][0] > hand0[0] + 0.05  # hand forward


def test_lumbar_signs(s01):
    model, data, _ = s01
    rest = posed(model, data)
    head0 = rest.body(cv.HEAD).xpos.copy()
    shoulder_r0 = rest.body("upper_arm_r").xpos.copy()
    assert posed(model, data, lumbar_flex=20).body(cv.HEAD).xpos[0] > head0[0] + 0.1
    assert posed(model, data, lumbar_bend=20).body(cv.HEAD).xpos[1] > head0[1] + 0.1
    assert posed(model, data, lumbar_rot=20).body("upper_arm_r").xpos[0] > shoulder_r0[0] + 0.05


def test_muscles_one_per_hinge_in_order(s01):
    model, data, _ = s01
    names = cv.human_joint_names()
    assert [model.actuator(i).name for i in range(model.nu)] == [cv.muscle(n) for n in names]
    for i, name in enumerate(names):
        base = name[:-2] if name[-2:] in ("_l", "_r") else name
        tau = cv.JOINT_TORQUE_NM_PER_KG[base] * 70.0
        np.testing.assert_allclose(model.actuator_ctrlrange[i], [-tau, tau])
        np.testing.assert_allclose(model.actuator_forcerange[i], [-tau, tau])
    # gear 1: a command of 7 N m is 7 N m of generalised force on that joint, + along its axis
    data.qpos[:] = model.qpos0
    data.qvel[:] = 0
    data.ctrl[:] = 0
    data.ctrl[names.index("knee_l")] = 7.0
    mujoco.mj_forward(model, data)
    dof = model.joint("knee_l").dofadr[0]
    assert data.qfrc_actuator[dof] == pytest.approx(7.0)
    assert np.count_nonzero(data.qfrc_actuator) == 1


def test_soles_flat_on_the_ground_at_qpos0(s01):
    model, data, _ = s01
    mujoco.mj_kinematics(model, data)
    for s in ("l", "r"):
        for c in CONTACTS:
            g = model.geom(f"{c}_{s}").id
            assert data.geom_xpos[g][2] - model.geom_size[g][0] == pytest.approx(0, abs=1e-9)
        for site in (cv.sided(cv.HEEL, "left" if s == "l" else "right"), f"toe_{s}"):
            assert data.site(site).xpos[2] == pytest.approx(0, abs=1e-9)
    assert data.site("toe_l").xpos[0] - data.site("heel_l").xpos[0] > 0.15  # heel behind toe


def test_only_the_feet_collide_and_all_geoms_are_grouped(s01):
    model, _, _ = s01
    foot = {model.geom(f"{c}_{s}").id for c in CONTACTS for s in ("l", "r")}
    for g in range(model.ngeom):
        assert model.geom_group[g] == cv.HUMAN_GEOM_GROUP
        if g in foot:
            assert (model.geom_contype[g], model.geom_conaffinity[g]) == (2, 1)
            assert model.geom_priority[g] > 0  # its stiff solref wins in every contact
            assert tuple(model.geom_solref[g]) == FOOT_SOLREF  # torque motors
        else:
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
    # two foot geoms never collide with each other: neither's contype meets the other's affinity
    assert cv.FOOT_CONTYPE & cv.TERRAIN_CONTYPE == 0


def test_imu_site_frames(s01):
    model, data, _ = s01
    posed(model, data)
    for site in cv.IMU_SITES.values():
        r = data.site(site).xmat.reshape(3, 3)  # columns: site axes in the world
        np.testing.assert_allclose(r[:, 0], [0, 0, 1], atol=1e-12)  # x up the segment
        np.testing.assert_allclose(r[:, 1], [0, 1, 0], atol=1e-12)  # y to the left
        np.testing.assert_allclose(r[:, 2], [-1, 0, 0], atol=1e-12)  # z posterior
    hip = data.body("thigh_l").xpos
    assert data.site(cv.IMU_BACK).xpos[0] < -0.08  # behind the hips: posterior pelvis
    thigh = data.site("imu_thigh_l")
    assert thigh.xpos[0] > 0.05  # on the anterior skin
    assert hip[2] - thigh.xpos[2] == pytest.approx(0.5 * 0.245 * 1.78)  # mid-thigh
    # flexing the hip rotates the thigh IMU about its own y axis (the sagittal axis)
    d = posed(model, data, hip_flex_l=30)
    r = d.site("imu_thigh_l").xmat.reshape(3, 3)
    np.testing.assert_allclose(r[:, 1], [0, 1, 0], atol=1e-12)
    assert r[0, 0] < 0  # x (up the thigh) tips backward as the knee comes forward


def test_chest_camera_sees_the_ground_ahead(s01):
    model, data, _ = s01
    posed(model, data)
    cam = data.cam(cv.CHEST_CAMERA)
    r = cam.xmat.reshape(3, 3)
    view = -r[:, 2]  # MuJoCo cameras look along their -z
    assert math.degrees(math.atan2(-view[2], view[0])) == pytest.approx(45.0)
    assert abs(view[1]) < 1e-12
    assert cam.xpos[2] == pytest.approx(0.72 * 1.78)  # sternum height
    assert cam.xpos[0] > data.body(cv.TORSO).xpos[0]  # on the front of the chest
    fovy = model.cam_fovy[model.camera(cv.CHEST_CAMERA).id]
    assert fovy == 58
    # where the optical axis and the top/bottom image rows meet a level floor at z = 0
    hits = []
    for pitch in (45 - fovy / 2, 45, 45 + fovy / 2):
        hits.append(cam.xpos[2] / math.tan(math.radians(pitch)) + cam.xpos[0])
    assert hits[2] < 0.5 and hits[0] > 3.0  # 0.5-3 m ahead is inside the vertical view


def test_stands_on_a_floor_with_small_penetration_and_no_slip():
    """Joints held by stiff springs, the pelvis kept upright: the feet carry the weight."""
    subject = get_subject("S05")
    arena = mjcf.RootElement(model="arena")
    arena.option.timestep = 0.002
    arena.option.integrator = "implicitfast"
    arena.option.cone = "elliptic"
    arena.worldbody.add("geom", type="plane", size=[5, 5, 0.1])
    attach_to_arena(arena, build_subject_model(subject, ExoConfig()))
    model, data, _ = compile_root(arena)
    hinges = [model.joint(qualified(n)).id for n in cv.human_joint_names()]
    model.jnt_stiffness[hinges] = 3000.0  # springs to qpos0 (MuJoCo's default springref)
    model.dof_damping[model.jnt_dofadr[hinges]] = 100.0
    pelvis = model.body(qualified(cv.PELVIS)).id
    heel, normal = [], 0.0
    for k in range(1500):
        err = np.zeros(3)
        mujoco.mju_quat2Vel(err, data.qpos[3:7], 1.0)
        data.xfrc_applied[pelvis, :2] = -2000 * data.qpos[:2] - 200 * data.qvel[:2]
        data.xfrc_applied[pelvis, 3:] = -1500 * err - 100 * data.qvel[3:6]  # no vertical help
        mujoco.mj_step(model, data)
        if k in (499, 1499):
            heel.append(data.site(qualified("heel_l")).xpos.copy())
        if k >= 1000:  # mean normal force over the last second
            f6 = np.zeros(6)
            for i in range(data.ncon):
                mujoco.mj_contactForce(model, data, i, f6)
                normal += f6[0] / 500
    weight = model.body_subtreemass[0] * 9.81
    assert data.ncon == 2 * len(CONTACTS)  # every sphere of both feet
    assert set(data.contact.geom[:, 1]) <= {model.geom(qualified(f"{c}_{s}")).id
                                            for c in CONTACTS for s in ("l", "r")}  # fmt: skip
    assert normal == pytest.approx(weight, rel=0.02)
    assert -data.contact.dist.min() < 0.002  # penetration, m
    assert np.linalg.norm(heel[1][:2] - heel[0][:2]) < 1e-3  # slip over 2 s, m
    assert data.qpos[2] == pytest.approx(standing_pelvis_height(subject), abs=0.003)


def _impedance(r: float, solimp) -> float:
    """MuJoCo's constraint impedance d(r) (XML reference, solimp): dmin at r = 0 to dmax at
    r = width along the polynomial sigmoid with its midpoint and power, typed in by hand."""
    dmin, dmax, width, mid, power = solimp
    x = min(max(r / width, 0.0), 1.0)
    if x <= mid:
        y = x**power / mid ** (power - 1)
    else:
        y = 1 - (1 - x) ** power / (1 - mid) ** (power - 1)
    return dmin + y * (dmax - dmin)


def _servo_foot_sphere():
    """The compiled left heel sphere of S01 built with joint servos: (size, solref, solimp)."""
    n = len(cv.human_joint_names())
    model, _, _ = compile_root(
        build_humanoid(get_subject("S01"), ServoActuation((1.0,) * n, (1.0,) * n))
    )
    g = model.geom("heel_med_l").id
    return float(model.geom_size[g][0]), model.geom_solref[g].copy(), model.geom_solimp[g].copy()


def test_servo_feet_use_the_direct_contact_damping_within_its_stable_bound():
    """With servos the spheres' solref is the direct (-k, -b) pair; the damper's semi-implicit
    step v' = v (1 - b dt dmax) must contract every mode, servo-damped or not: b dt dmax < 2."""
    _, solref, solimp = _servo_foot_sphere()
    assert tuple(solref) == FOOT_SOLREF_SERVO
    k, b = -solref[0] / solimp[1] ** 2, -solref[1] / solimp[1]
    assert b * 0.002 * solimp[1] < 2.0  # 0.002 s: the world's physics step
    assert k == pytest.approx(1 / (solimp[1] * FOOT_SOLREF[0]) ** 2)  # the time-constant k


@pytest.mark.parametrize("servo", [False, True])
def test_a_loaded_foot_sphere_rests_at_the_penetration_mujoco_predicts(servo):
    """A body resting on one foot sphere sinks until the soft contact holds it: at rest
    0 = d aref + (1 - d) a0 with aref = K d(r) r and a0 = -g, so r = (1 - d) g / (d^2 K)
    (MuJoCo, Computation: soft constraints), K = 1/(dmax timeconst dampratio)^2 for the
    time-constant solref and K = -solref[0] / dmax^2 for the direct one. The body's mass does
    not enter: 80 kg, the whole person on one sphere, rests as deep as 1 kg."""
    if servo:
        radius, solref, solimp = _servo_foot_sphere()
        big_k = -solref[0] / solimp[1] ** 2
    else:
        model, _, _ = compile_root(build_humanoid(get_subject("S01")))
        g = model.geom("heel_med_l").id
        radius, solref, solimp = model.geom_size[g][0], model.geom_solref[g], model.geom_solimp[g]
        big_k = 1 / (solimp[1] * solref[0] * solref[1]) ** 2
    r = 0.0
    for _ in range(100):  # fixed point of r = (1 - d(r)) g / (d(r)^2 K)
        d = _impedance(r, solimp)
        r = (1 - d) * 9.81 / (d * d * big_k)
    arena = mjcf.RootElement(model="drop")
    arena.option.timestep = 0.002
    arena.option.integrator = "implicitfast"
    arena.option.cone = "elliptic"
    arena.worldbody.add("geom", type="plane", size=[1, 1, 0.1])
    body = arena.worldbody.add("body", pos=[0, 0, radius])
    body.add("freejoint")
    body.add("inertial", pos=[0, 0, 0], mass=80.0, diaginertia=[1, 1, 1])
    body.add("geom", type="sphere", size=[radius], solref=list(solref), solimp=list(solimp),
             priority=1)  # fmt: skip
    model, data, _ = compile_root(arena)
    for _ in range(1000):  # 2 s: settled
        mujoco.mj_step(model, data)
    assert data.ncon == 1
    assert -data.contact[0].dist == pytest.approx(r, rel=1e-3)
    assert r < 2e-5  # m: microns; the walk's centimetre dips are all strikes (humanoid.py)


def test_attached_names_and_root_pose():
    subject = custom_subject(1.95, 95.0, "male")
    arena = mjcf.RootElement(model="arena")
    attach_to_arena(arena, build_subject_model(subject, ExoConfig()))
    model, data, _ = compile_root(arena)
    assert model.joint(qualified(cv.ROOT)).type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.joint(qualified(cv.ROOT)).qposadr[0] == 0
    for name in [*cv.IMU_SITES.values(), "heel_l", "toe_r", "thigh_cuff_l", "exo_cuff_r"]:
        assert model.site(qualified(name)) is not None
    assert model.camera(qualified(cv.CHEST_CAMERA)) is not None
    assert model.actuator(qualified("exo_motor_l")) is not None
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qpos[:3], [0, 0, standing_pelvis_height(subject)])
    np.testing.assert_allclose(data.body(qualified(cv.PELVIS)).xpos, data.qpos[:3])
    assert data.site(qualified("heel_r")).xpos[2] == pytest.approx(0, abs=1e-9)
