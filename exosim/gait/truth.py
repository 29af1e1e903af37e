"""Ground truth of a walk, recorded at every control tick, and the events derived from it.

Recorded per tick (:class:`TruthRecorder`, keys of :meth:`TruthRecorder.arrays`, SI units):

- ``truth/t`` (K,) s; ``truth/ref_t`` (K,) the engine's (warped) reference time, s;
- ``truth/thigh_deg`` (K, 2) true thigh angle [left, right], deg, + = flexion
  (:func:`exosim.conventions.thigh_angle`, not zeroed);
- ``truth/human_torque_nm`` (K, J) the person's own actuator torques, N m, conventions order
  and signs; ``truth/exo_torque_nm`` (K, 2) the exo motors' torques (zeros without exo);
- ``truth/grf_n`` (K, 2, 3) ground reaction force on each foot, N, world frame;
- ``truth/residual_n`` (K, 3) and ``truth/residual_nm`` (K, 3): the residual wrench on the
  pelvis (force at its CoM, world; torque, world);
- ``truth/penetration_m`` (K, 2) deepest foot-sphere penetration into the terrain, m;
- ``truth/sphere_xyz`` (K, 2, S, 3) contact-sphere centres, m (S per foot, in
  ``humanoid.FOOT_CONTACTS`` order); ``truth/sphere_contact`` (K, 2, S) whether each
  sphere touches the terrain; ``truth/pelvis_xyz`` (K, 3).

Derived offline (pure functions; :func:`derive`):

- heel strike / toe off per leg: rising / falling edges of the foot's vertical GRF through
  ``CONTACT_N`` (debounced: a contact or a flight shorter than ``MIN_PHASE_S`` is ignored);
- maximum hip extension (MHE) per leg: the minimum of the true thigh angle within each
  stance (heel strike to toe off);
- true gait phase per leg: 0 at each MHE, linear in time to 1 at the next; NaN before the
  first and after the last MHE;
- stride label: the stride MHE_k -> MHE_k+1 takes the label of the planned footstep that
  the leg's swing in that stride lands on (the first footstep of that leg planned after the
  engine's reference time at MHE_k);
- the oracle forecast at each MHE: ``reference.intended_thigh_next_stride`` at the reference
  time of the MHE (minus ``ORACLE_LEAD_S``, so that a true MHE a little after the planned one
  still names the same stride);
- stance slip: per stance of a foot, the largest horizontal displacement of a contact
  sphere's centre while that sphere stays in contact, m.
"""

from __future__ import annotations

from dataclasses import dataclass

from exosim import conventions as cv

import mujoco
import numpy as np

CONTACT_N = 20.0  # vertical GRF above this is a foot contact, N
MIN_PHASE_S = 0.08  # contacts or flights shorter than this are debounced away, s
MHE_PRE_CONTACT_S = 0.15  # an MHE may fall this long before its stance's contact, s
MHE_POST_TOE_OFF_S = 0.1  # and this long after its toe off, s
ORACLE_LEAD_S = 0.15


class TruthRecorder:
    """Append the ground truth of one control tick with :meth:`record` (see module doc)."""

    def __init__(self, world, engine):
        m, h = world.model, world.handles
        self.adr = engine.adr
        self._side_of_geom = {}
        for k in range(len(cv.SIDES)):
            for j, g in enumerate(self.adr.sphere_geoms[k]):
                self._side_of_geom[int(g)] = (k, j)
        self._exo = np.array([h.exo_motor[s] for s in cv.SIDES]) if h.exo_motor else None
        self._acts = h.human_actuators
        self._rows: dict[str, list] = {k: [] for k in _KEYS}
        self._f6 = np.zeros(6)
        self._nbody = m.nbody

    def record(self, world, engine) -> None:
        m, d, h = world.model, world.data, world.handles
        grf = np.zeros((2, 3))
        pen = np.zeros(2)
        touch = np.zeros(self.adr.sphere_geoms.shape, dtype=bool)
        # the contact fields as arrays, read once (a d.contact[i] view per contact cost more
        # than the rest of the contact's work)
        con = d.contact
        geom1, geom2 = con.geom1.tolist(), con.geom2.tolist()
        frames, dists = con.frame, con.dist
        for i in range(d.ncon):
            g1, g2 = geom1[i], geom2[i]
            hit = self._side_of_geom.get(g2) or self._side_of_geom.get(g1)
            if hit is None:
                continue
            k, j = hit
            mujoco.mj_contactForce(m, d, i, self._f6)
            fw = frames[i].reshape(3, 3).T @ self._f6[:3]  # on geom2, world frame
            grf[k] += fw if g2 in self._side_of_geom else -fw
            pen[k] = max(pen[k], -float(dists[i]))
            touch[k, j] = True
        r = self._rows
        r["t"].append(float(d.time))
        r["ref_t"].append(float(engine.tau))
        r["thigh_deg"].append([np.degrees(h.thigh_angle(d, s)) for s in cv.SIDES])
        r["human_torque_nm"].append(d.actuator_force[self._acts].copy())
        r["exo_torque_nm"].append(
            d.actuator_force[self._exo].copy() if self._exo is not None else np.zeros(2)
        )
        r["grf_n"].append(grf)
        r["residual_n"].append(engine.residual[:3].copy())
        r["residual_nm"].append(engine.residual[3:].copy())
        r["penetration_m"].append(pen)
        r["sphere_xyz"].append(d.geom_xpos[self.adr.sphere_geoms].copy())
        r["sphere_contact"].append(touch)
        r["pelvis_xyz"].append(d.qpos[h.root_qpos : h.root_qpos + 3].copy())

    def arrays(self) -> dict[str, np.ndarray]:
        return {f"truth/{k}": np.asarray(v) for k, v in self._rows.items()}


_KEYS = (
    "t",
    "ref_t",
    "thigh_deg",
    "human_torque_nm",
    "exo_torque_nm",
    "grf_n",
    "residual_n",
    "residual_nm",
    "penetration_m",
    "sphere_xyz",
    "sphere_contact",
    "pelvis_xyz",
)


# --- offline derivations (pure) ------------------------------------------------------------------
def debounce(on: np.ndarray, t: np.ndarray, min_s: float = MIN_PHASE_S) -> np.ndarray:
    """Boolean series ``on`` whose state changes only when the new state lasts ``min_s`` s.

    A change is dated to its first tick, so chatter (brief lift-offs within a stance, brief
    touches within a swing) is ignored without delaying the events.
    """
    on = np.asarray(on, bool)
    out = np.empty_like(on)
    if on.size == 0:
        return out
    state = bool(on[0])
    k = 0
    while k < on.size:
        if on[k] == state:
            out[k] = state
            k += 1
            continue
        j = k
        while j < on.size and on[j] != state:
            j += 1
        if j == on.size or t[j - 1] - t[k] >= min_s:
            state = not state
            out[k:j] = state
        else:
            out[k:j] = state
        k = j
    return out


def contact_events(t: np.ndarray, fz: np.ndarray, threshold_n: float = CONTACT_N):
    """(heel strikes, toe offs), s: rising / falling edges of ``fz > threshold_n`` (debounced)."""
    on = debounce(np.asarray(fz) > threshold_n, t)
    dx = np.diff(on.astype(int))
    return t[1:][dx > 0], t[1:][dx < 0]


def mhe_times(t: np.ndarray, thigh: np.ndarray, hs: np.ndarray, to: np.ndarray) -> np.ndarray:
    """Times, s, of the thigh-angle minimum of each stance: within [heel strike -
    ``MHE_PRE_CONTACT_S``, next toe off + ``MHE_POST_TOE_OFF_S``].

    The window opens a little before contact because on stair descent the thigh comes down
    from the swing onto its minimum at the forefoot contact and flexes through the whole
    stance. A window whose lowest sample is its FIRST has no MHE: the thigh was still
    coming down there (e.g. contact chatter at the first step). A minimum at the window's
    end is kept. The window closes a little after toe off because the thigh can still be
    extending as the toes leave the ground (ramps, the last stride before a flight): a
    window shut at toe off put the MHE there, up to 80 ms before the thigh's minimum.
    """
    out = []
    for a in hs:
        later = to[to > a]
        if not len(later):
            break
        m = (t >= a - MHE_PRE_CONTACT_S) & (t <= later[0] + MHE_POST_TOE_OFF_S)
        if m.sum() >= 2:
            k = int(np.argmin(thigh[m]))
            if k == 0:
                continue
            out.append(float(t[m][k]))
    return np.array(out)


def gait_phase(t: np.ndarray, mhe: np.ndarray) -> np.ndarray:
    """Phase in [0, 1): 0 at each MHE, linear in time between MHEs; NaN outside them."""
    ph = np.full(len(t), np.nan)
    for a, b in zip(mhe[:-1], mhe[1:], strict=True):
        m = (t >= a) & (t < b)
        ph[m] = (t[m] - a) / (b - a)
    return ph


def stance_slip(t, xyz: np.ndarray, touch: np.ndarray, hs: np.ndarray, to: np.ndarray):
    """Per stance [hs, next to]: max horizontal displacement (m) of any sphere centre over a
    run of ticks in which that sphere stays in contact. ``xyz`` (K, S, 3), ``touch`` (K, S)."""
    out = []
    for a in hs:
        later = to[to > a]
        b = later[0] if len(later) else t[-1]
        m = np.flatnonzero((t >= a) & (t <= b))
        worst = 0.0
        for j in range(xyz.shape[1]):
            on = touch[m, j]
            start = None
            for k, flag in enumerate(on):
                if flag and start is None:
                    start = k
                if start is not None and (not flag or k == len(on) - 1):
                    seg = xyz[m[start : k + 1], j, :2]
                    worst = max(worst, float(np.max(np.linalg.norm(seg - seg[0], axis=1))))
                    start = None
        out.append(worst)
    return np.array(out)


@dataclass(frozen=True, eq=False)
class LegTruth:
    """Events and strides of one leg. Times s; ``labels`` per stride (K-1 for K MHEs)."""

    heel_strike: np.ndarray
    toe_off: np.ndarray
    mhe: np.ndarray
    labels: tuple[str, ...]
    phase: np.ndarray  # (ticks,) true gait phase
    slip_m: np.ndarray  # per stance
    oracle_deg: np.ndarray  # (K, 100) intended thigh of the stride starting at each MHE


def stride_labels(plan, side: str, mhe: np.ndarray, ref_t_at_mhe: np.ndarray) -> tuple[str, ...]:
    """Label of each stride MHE_k -> MHE_k+1: the label of the first footstep of ``side``
    planned to land after the reference time of MHE_k."""
    steps = [f for f in plan.of_side(side) if not f.standing]
    out = []
    for tr in ref_t_at_mhe[:-1]:
        nxt = next((f for f in steps if f.t_contact > tr), None)
        out.append(nxt.label if nxt is not None else steps[-1].label if steps else "LW")
    return tuple(out)


def derive(arrays: dict[str, np.ndarray], reference) -> dict[str, LegTruth]:
    """Per side: :class:`LegTruth` from recorded ``truth/*`` arrays and the walk's reference."""
    t = arrays["truth/t"]
    ref_t = arrays["truth/ref_t"]
    out = {}
    for k, s in enumerate(cv.SIDES):
        hs, to = contact_events(t, arrays["truth/grf_n"][:, k, 2])
        mhe = mhe_times(t, arrays["truth/thigh_deg"][:, k], hs, to)
        rt = np.interp(mhe, t, ref_t) if len(mhe) else np.zeros(0)
        labels = stride_labels(reference.plan, s, mhe, rt) if len(mhe) > 1 else ()
        xyz, touch = arrays["truth/sphere_xyz"][:, k], arrays["truth/sphere_contact"][:, k]
        slip = stance_slip(t, xyz, touch, hs, to)
        oracle = np.array([reference.intended_thigh_next_stride(s, max(r - ORACLE_LEAD_S, 0.0))
                           for r in rt]).reshape(-1, 100)  # fmt: skip
        out[s] = LegTruth(hs, to, mhe, labels, gait_phase(t, mhe), slip, oracle)
    return out


def derived_arrays(legs: dict[str, LegTruth]) -> dict[str, np.ndarray]:
    """The derived truth as npz arrays: ``truth/<side>/{heel_strike,toe_off,mhe,labels,...}``."""
    out = {}
    for s, g in legs.items():
        p = f"truth/{s}"
        out[f"{p}/heel_strike"] = g.heel_strike
        out[f"{p}/toe_off"] = g.toe_off
        out[f"{p}/mhe"] = g.mhe
        out[f"{p}/stride_label"] = np.array(g.labels, dtype="<U2")
        out[f"{p}/phase"] = g.phase
        out[f"{p}/stance_slip_m"] = g.slip_m
        out[f"{p}/oracle_thigh_deg"] = g.oracle_deg
    return out
