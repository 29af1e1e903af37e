"""The walk NLP's pieces against hand-computed expectations: the knot grid, the non-uniform
second difference (exact on quadratics), and a tiny standing problem whose ankles must stay
on their footholds (checked with an independent planar forward kinematics)."""

from __future__ import annotations

import math

from exosim.gait import stride_opt as so

import numpy as np
import pytest


def test_knot_grid_holds_events_and_no_tiny_gaps():
    ev = np.array([0.105, 0.31, 0.3105, 0.77])
    k = so.knot_grid(0.0, 1.0, ev, 0.05)
    assert k[0] == 0.0 and k[-1] == pytest.approx(1.0)
    for e in (0.105, 0.31, 0.77):
        assert np.min(np.abs(k - e)) < 1e-12
    assert np.all(np.diff(k) >= 0.15 * 0.05 - 1e-12)
    assert np.all(np.diff(k) <= 0.05 * 1.3 + 1e-12)


def test_second_difference_is_exact_on_a_quadratic():
    t = np.sort(np.random.default_rng(0).uniform(0, 2, 40))
    x = 3.0 * t**2 - t + 1.0  # x'' = 6 everywhere
    np.testing.assert_allclose(so._second_diff_matrix(t) @ x, 6.0, rtol=1e-9)


def _standing_problem(n: int, L1: float = 0.42, L2: float = 0.42):
    t = np.linspace(0.0, (n - 1) * 0.05, n)
    sides = ("left", "right")
    ank = np.tile([0.05, 0.0], (n, 1))  # both ankles 5 cm ahead of the pelvis, on z = 0
    zeros = np.zeros(n)

    def per_side(v):
        return {s: v.copy() if isinstance(v, np.ndarray) else v for s in sides}

    prob = so.WalkProblem(
        t=t,
        hip_off=per_side(np.zeros((n, 2))),
        stance=per_side(np.ones(n, bool)),
        ankle=per_side(ank),
        pitch=per_side(zeros),
        thigh=per_side(zeros),
        knee=per_side(np.full(n, math.radians(20.0))),  # wants a bent knee
        ankle_df=per_side(zeros),
        step_id=per_side(np.zeros((n, 2), int)),
        step_w=per_side(np.column_stack([np.ones(n), zeros])),
        thigh_mean=per_side(np.zeros((n, 2))),
        clear=per_side(zeros),
        knee_floor=np.full(n, math.radians(5.0)),
        sole=np.array([[-0.05, -0.05], [0.15, -0.05]]),
        height_at=lambda x: np.zeros_like(x),
        n_steps=1,
        thigh_len=L1,
        shank_len=L2,
    )
    init = so.WalkSolution(
        zeros, np.full(n, 0.8), per_side(zeros), per_side(np.full(n, 0.2)), per_side(zeros),
        per_side(np.zeros(1)), per_side(np.zeros(1)), 0, "guess",
    )  # fmt: skip
    return prob, init


@pytest.mark.parametrize(
    "n, cfg",
    [
        (21, so.SmoothConfig()),  # one NLP over the whole problem
        (75, so.SmoothConfig(window_knots=20, window_advance=12)),  # receding windows
    ],
)
def test_standing_problem_keeps_the_feet_and_the_knee_floor(n, cfg):
    L1, L2 = 0.42, 0.42
    prob, init = _standing_problem(n, L1, L2)
    sol = so.smooth_walk(prob, init, cfg)
    assert sol.status == "Solve_Succeeded"
    for s in ("left", "right"):
        th, kn = sol.th[s], sol.kn[s]
        ax = sol.px + L1 * np.sin(th) + L2 * np.sin(th - kn)
        az = sol.pz - L1 * np.cos(th) - L2 * np.cos(th - kn)
        np.testing.assert_allclose(ax, 0.05, atol=1e-6)
        np.testing.assert_allclose(az, 0.0, atol=1e-6)
        assert kn.min() >= math.radians(5.0) - 1e-6
    # the pelvis sits where the legs' knee is a compromise: below full reach
    assert sol.pz.max() < math.hypot(L1 + L2, 0.05)
    # nothing in the problem changes with time: the optimum is constant, so no window seam
    # may show (a step or kink of the pelvis where one window hands over to the next)
    assert np.ptp(sol.pz) < 1e-4 and np.ptp(sol.px) < 1e-4
