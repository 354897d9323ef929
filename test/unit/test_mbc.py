"""Discrete, scheduled model-based compensator: equivalence, anti-windup, scheduling, determinism."""
import math
import time

import numpy as np
import pytest
from scipy.linalg import expm

from sub_autopilot.design.pipeline import thesis_designs
from sub_autopilot.mbc import DiscreteMBC, clip_errors, discretize
from sub_autopilot.schedule import GainSchedule, error_limits


@pytest.fixture(scope="module")
def sched():
    return GainSchedule(thesis_designs(analysis=False).values())


@pytest.fixture(scope="module")
def mbc_factory(sched):
    built = DiscreteMBC(sched, period_s=0.1)

    def make():
        m = DiscreteMBC.__new__(DiscreteMBC)
        m.__dict__.update(built.__dict__)
        m._v = np.zeros_like(built._v)
        m.reset()
        return m
    return make


def _surface_lag(rate_rad_s, travel_rad):
    """Lag 0.1 rad/s with rate and travel limits on its output (what the actuator node applies)."""
    def step(delta, u, h):
        a = math.exp(-0.1 * h)
        free = a * delta + (1.0 - a) * u        # exact lag over h with u held
        moved = np.clip(free - delta, -rate_rad_s * h, rate_rad_s * h)
        return np.clip(delta + moved, -travel_rad, travel_rad)
    return step


def _run(sched, mbc, speed, psi_order, z_order, t_end, naive=False, rate=math.inf, travel=math.inf, sub=10):
    """Linear 20 kt plant + limited lag + DiscreteMBC. naive: the estimator uses its own lag states."""
    A, _, _ = sched.at(speed)
    Ap, Bp = A[:10, :10], A[:10, 10:]
    h = mbc.period_s / sub
    M = expm(np.block([[Ap, Bp], [np.zeros((2, 12))]]) * h)
    phi, gam = M[:10, :10], M[:10, 10:]
    lag = _surface_lag(rate, travel)
    x = np.zeros(10)
    delta = np.zeros(2)
    lp, lz = error_limits(speed)
    out = []
    for _k in range(int(round(t_end / mbc.period_s))):
        ep, ez, _ = clip_errors(psi_order - x[8], z_order - x[9], speed)
        seen = mbc.z[10:12].copy() if naive else delta
        u = mbc.update(ep, ez, seen, speed)
        for _j in range(sub):
            delta = lag(delta, u, h)
            x = phi @ x + gam @ delta
        out.append([x[8], x[9], delta[0], delta[1], u[0], u[1]])
    return np.array(out)


def test_actual_deflections_equal_the_thesis_compensator_when_unsaturated(sched, mbc_factory):
    # With no rate/travel limit the lag output the actuator reports is the estimator's own lag
    # state, so feeding it back changes nothing (the thesis's compensator, eqs. 4.4-4.5).
    a = _run(sched, mbc_factory(), 20.0, math.radians(10), 30.0, 120.0, naive=False)
    b = _run(sched, mbc_factory(), 20.0, math.radians(10), 30.0, 120.0, naive=True)
    diff = np.max(np.abs(a - b))
    assert diff < 1e-9, f"max difference {diff:.3e}"


def test_estimator_fed_actual_deflections_does_not_wind_up(sched, mbc_factory):
    # Issue 6: 90 deg / 300 ft order with 12 deg/s rate and 40 deg travel limits. The estimator
    # that sees the real surfaces dives straight to 300 ft; the naive one (its own lag states)
    # first climbs tens of feet the wrong way and is still far off at 500 s.
    rate, travel = math.radians(12.0), math.radians(40.0)
    aw = _run(sched, mbc_factory(), 20.0, math.radians(90), 300.0, 700.0, rate=rate, travel=travel)
    nv = _run(sched, mbc_factory(), 20.0, math.radians(90), 300.0, 700.0, naive=True, rate=rate, travel=travel)
    assert aw[:, 1].min() > -1.0, f"anti-windup: went {-aw[:, 1].min():.1f} ft the wrong way"
    assert aw[:, 1].max() < 300.0 * 1.03, f"anti-windup depth overshoot {aw[:, 1].max() - 300:.1f} ft"
    assert abs(aw[-1, 1] - 300.0) < 0.03 * 300.0, f"anti-windup depth at 700 s {aw[-1, 1]:.1f} ft"
    assert abs(math.degrees(aw[-1, 0]) - 90.0) < 0.03 * 90.0, f"heading at 700 s {math.degrees(aw[-1, 0]):.2f}"
    assert nv[:, 1].min() < -20.0, f"naive compensator should show wind-up; min depth {nv[:, 1].min():.1f} ft"
    assert abs(nv[5000 - 1, 1] - 300.0) > 30.0, f"naive depth at 500 s {nv[4999, 1]:.1f} ft"


def test_same_inputs_give_bitwise_same_outputs(sched):
    rng = np.random.default_rng(7)
    seq = [(rng.normal(0, 0.05), rng.normal(0, 3), rng.normal(0, 0.05, 2), rng.uniform(3, 32)) for _ in range(300)]
    a, b = DiscreteMBC(sched), DiscreteMBC(sched)
    ua = np.array([a.update(*s) for s in seq])
    ub = np.array([b.update(*s) for s in seq])
    assert np.array_equal(ua, ub)


def test_speed_outside_the_schedule_is_clamped_and_flagged(sched, mbc_factory):
    m1, m2 = mbc_factory(), mbc_factory()
    u_hi = m1.update(0.05, 5.0, (0.0, 0.0), 35.0)
    assert m1.speed_clamped and m1.scheduled_speed_kt == 20.0
    u_20 = m2.update(0.05, 5.0, (0.0, 0.0), 20.0)
    assert not m2.speed_clamped
    assert np.array_equal(u_hi, u_20), "35 kt must use the 20 kt design, not an extrapolation"
    m1.update(0.05, 5.0, (0.0, 0.0), 3.0)
    assert m1.speed_clamped and m1.scheduled_speed_kt == 5.0


@pytest.mark.parametrize("speed", [5.0, 7.0, 9.975, 10.0, 10.0 + 1e-9, 14.33, 19.999, 20.0])
def test_discrete_matrices_are_continuous_and_match_exact_discretization(sched, mbc_factory, speed):
    m = mbc_factory()
    A, G, H = sched.at(speed)
    exact = discretize(A, sched.B, sched.C, G, H, m.period_s)
    cached = m.matrices_at(speed)
    err = np.max(np.abs(cached - exact)) / np.max(np.abs(exact))
    assert err < 1e-6, f"{speed} kt: cached vs exact ZOH relative error {err:.2e}"
    near = m.matrices_at(speed + 1e-7)
    jump = np.max(np.abs(near - cached)) / np.max(np.abs(exact))
    assert jump < 1e-6, f"{speed} kt: jump {jump:.2e} over 1e-7 kt"


def test_zoh_model_part_is_exact(sched):
    # Phi, Gamma from the update matrix reproduce expm of the model with the command held.
    A, G, H = sched.at(20.0)
    Ts = 0.1
    K = discretize(A, sched.B, sched.C, np.zeros_like(G), np.zeros_like(H), Ts)
    n = A.shape[0]
    M = expm(np.block([[A, sched.B], [np.zeros((2, n + 2))]]) * Ts)
    np.testing.assert_allclose(K[2:, :n], M[:n, :n], rtol=1e-10, atol=1e-12)


def test_reset_zeroes_the_estimate_and_sets_the_lags(mbc_factory):
    m = mbc_factory()
    for _ in range(20):
        m.update(0.1, 5.0, (0.01, -0.01), 12.0)
    assert np.any(m.state[:10] != 0.0)
    m.reset((0.02, -0.03))
    s = m.state
    assert not s[:10].any() and s[10] == 0.02 and s[11] == -0.03
    u = m.update(0.0, 0.0, (0.02, -0.03), 12.0)
    _, G, _ = m.schedule.at(12.0)
    np.testing.assert_allclose(u, -G[:, 10:] @ np.array([0.02, -0.03]), rtol=1e-12)


@pytest.mark.parametrize("args,match", [
    ((float("nan"), 0.0, (0, 0), 10.0), "errors must be finite"),
    ((0.0, float("inf"), (0, 0), 10.0), "errors must be finite"),
    ((0.0, 0.0, (0, float("nan")), 10.0), "delta_actual"),
    ((0.0, 0.0, (0, 0, 0, 0), 10.0), "delta_actual"),
    ((0.0, 0.0, (0, 0), float("nan")), "speed_kt"),
])
def test_bad_inputs_raise_naming_the_value(mbc_factory, args, match):
    m = mbc_factory()
    with pytest.raises(ValueError, match=match):
        m.update(*args)


def test_three_surface_deflections_are_accepted(mbc_factory):
    a, b = mbc_factory(), mbc_factory()
    ua = a.update(0.01, 1.0, (0.02, 0.5, -0.01), 15.0)
    ub = b.update(0.01, 1.0, (0.02, -0.01), 15.0)
    assert np.array_equal(ua, ub)


def test_invalid_period_is_rejected(sched):
    with pytest.raises(ValueError, match="-0.1"):
        DiscreteMBC(sched, period_s=-0.1)


def test_clip_errors_uses_the_thesis_limits():
    ep, ez, clipped = clip_errors(math.radians(30), -50.0, 20.0)
    assert ep == pytest.approx(math.radians(10)) and ez == -10.0 and clipped
    ep, ez, clipped = clip_errors(math.radians(3), 2.0, 7.0)
    assert ep == pytest.approx(math.radians(3)) and ez == 2.0 and not clipped
    ep, ez, clipped = clip_errors(math.radians(-30), 50.0, 7.0)
    assert ep == pytest.approx(math.radians(-5)) and ez == 4.0 and clipped


def test_update_is_cheap(mbc_factory):
    # The controller runs at 10 Hz; an update must stay far below that budget (target: tens of us).
    m = mbc_factory()
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(1000):
            m.update(0.01, 1.0, (0.0, 0.0), 5.0 + 0.01 * k)
        best = min(best, (time.perf_counter() - t0) / 1000)
    assert best < 200e-6, f"update takes {best * 1e6:.1f} us"


def test_restored_state_continues_the_run_exactly(sched, mbc_factory):
    # Warm restart: a new compensator given the saved state produces the same commands.
    a = mbc_factory()
    for k in range(30):
        a.update(0.1, 8.0, (0.01 * k, -0.002 * k), 20.0)
    saved = a.state
    b = mbc_factory()
    b.restore(saved)
    for k in range(30):
        ua = a.update(0.05, 4.0, (0.1, -0.03), 20.0)
        ub = b.update(0.05, 4.0, (0.1, -0.03), 20.0)
        assert np.array_equal(ua, ub)
    with pytest.raises(ValueError, match="12 finite values"):
        b.restore(np.zeros(5))
