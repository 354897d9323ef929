"""Discrete, scheduled model-based compensator: equivalence, anti-windup, scheduling, determinism."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from sub_autopilot.design.pipeline import thesis_designs
from sub_autopilot.mbc import DiscreteMBC, discretize
from sub_autopilot.schedule import GainSchedule, error_limits


@pytest.fixture(scope="module")
def sched():
    return GainSchedule(thesis_designs(analysis=False).values())


@pytest.fixture(scope="module")
def mbc_factory(sched):
    built = DiscreteMBC(sched, period_s=0.1)

    def make():
        return built.rows(1)  # the same discretized grid, a fresh state

    return make


def _surface_lag(rate_rad_s, travel_rad):
    """Lag 0.1 rad/s with rate and travel limits on its output (what the actuator node applies)."""

    def step(delta, u, h):
        a = math.exp(-0.1 * h)
        free = a * delta + (1.0 - a) * u  # exact lag over h with u held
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
        ep = min(max(psi_order - x[8], -lp), lp)
        ez = min(max(z_order - x[9], -lz), lz)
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


@pytest.mark.parametrize(
    "args,match",
    [
        ((float("nan"), 0.0, (0, 0), 10.0), "errors must be finite"),
        ((0.0, float("inf"), (0, 0), 10.0), "errors must be finite"),
        ((0.0, 0.0, (0, float("nan")), 10.0), "delta_actual"),
        ((0.0, 0.0, (0, 0, 0, 0), 10.0), "delta_actual"),
        ((0.0, 0.0, (0, 0), float("nan")), "speed_kt"),
    ],
)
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


def test_error_limits_are_the_thesis_limits():
    assert error_limits(20.0) == (pytest.approx(math.radians(10)), 10.0)
    assert error_limits(15.0) == (pytest.approx(math.radians(10)), 10.0)
    assert error_limits(14.99) == (pytest.approx(math.radians(5)), 4.0)
    assert error_limits(7.0) == (pytest.approx(math.radians(5)), 4.0)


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
    with pytest.raises(ValueError, match="16 finite values"):
        b.restore(np.zeros(5))


# --------------------------------------------------------------------------- integral action


@pytest.fixture(scope="module")
def plant_sched():
    return GainSchedule.from_records(
        __import__("sub_autopilot.schedule", fromlist=["resolve_schedule"]).resolve_schedule("plant")
    )


def _disturbed(sched, speed, d_stern_rad, t_end=1500.0, hold=(False, False)):
    """Linear design plant (A's vehicle part) with a constant sternplane disturbance, depth held at 0."""
    m = DiscreteMBC(sched, period_s=0.1)
    A, _, _ = sched.at(speed)
    n = A.shape[0]
    keep = list(range(10))
    Ap, Bp = A[np.ix_(keep, keep)], A[np.ix_(keep, [n - 2, n - 1])]
    h = 0.1
    M = expm(np.block([[Ap, Bp], [np.zeros((2, 12))]]) * h)
    phi, gam = M[:10, :10], M[:10, 10:]
    x = np.zeros(10)
    delta = np.zeros(2)
    a = math.exp(-0.1 * h)
    zs = []
    for _ in range(int(t_end / h)):
        u = m.update(-x[8], -x[9], delta, speed, hold=hold)
        delta = a * delta + (1 - a) * u
        x = phi @ x + gam @ (delta + np.array([d_stern_rad, 0.0]))
        zs.append(x[9])
    return np.array(zs), m


def test_plant_schedule_has_integral_action_and_feedforward(plant_sched):
    assert plant_sched.integral and plant_sched.has_feedforward and plant_sched.n_states == 14
    assert 0.0 < plant_sched.integrator_rad_s(5.0) < plant_sched.integrator_rad_s(20.0)


def test_integral_action_rejects_a_constant_input_disturbance(plant_sched, sched):
    # A 0.1 deg sternplane offset (a turn's pitching moment, say): with integral action the depth
    # returns to its order; the thesis's compensator (no integrator) keeps a standing error.
    d = math.radians(0.1)
    z_int, m = _disturbed(plant_sched, 20.0, d)
    assert abs(z_int[-1]) < 0.05 * np.max(np.abs(z_int))
    assert abs(z_int[-1]) < 0.2
    z_thesis, _ = _disturbed(sched, 20.0, d)
    assert abs(z_thesis[-1]) > 5.0 * max(abs(z_int[-1]), 0.05)
    assert m.xi[1] != 0.0


def test_held_integrators_do_not_move(plant_sched):
    _, m = _disturbed(plant_sched, 20.0, math.radians(0.1), t_end=200.0, hold=(True, True))
    assert list(m.xi) == [0.0, 0.0]


def test_integrators_are_clamped_to_their_limit(plant_sched):
    m = DiscreteMBC(plant_sched, period_s=0.1)
    m.integrator_limit = (0.01, 2.0)
    for _ in range(20000):
        m.update(0.3, 40.0, (0.0, 0.0), 20.0)
    assert list(m.xi) == [0.01, 2.0]


def test_feedforward_is_not_fought_by_the_feedback(plant_sched):
    # Two degrees of freedom: with zero errors and the surfaces following the feedforward
    # exactly, the command is the feedforward itself (the estimator sees no deviation).
    m = DiscreteMBC(plant_sched, period_s=0.1)
    a = math.exp(-0.1 * 0.1)
    delta = np.zeros(2)
    ff = (math.radians(-0.2), math.radians(-3.0))
    for _ in range(600):
        u = m.update(0.0, 0.0, delta, 20.0, feedforward=ff)
        delta = a * delta + (1 - a) * u
    assert np.allclose(u, ff, atol=1e-9)
    assert np.allclose(delta, m.ff_lag, atol=1e-9)


def test_thesis_designs_are_unchanged_without_integral_or_feedforward(sched):
    # The thesis's compensator to the bit: no integrator state, no feedforward.
    m1, m2 = DiscreteMBC(sched, period_s=0.1), DiscreteMBC(sched, period_s=0.1)
    for k in range(50):
        u1 = m1.update(0.01 * k, 0.5 * k, (0.001 * k, -0.002 * k), 12.0)
        u2 = m2.update(0.01 * k, 0.5 * k, (0.001 * k, -0.002 * k), 12.0, feedforward=None, hold=(True, True))
        assert np.array_equal(u1, u2)
    assert not m1.integral and list(m1.xi) == [0.0, 0.0]


def test_feedforward_lag_keeps_decaying_when_the_feedforward_stops(plant_sched):
    # After a turn the autopilot passes no feedforward; the estimator must keep subtracting the
    # exact (decaying) lag output of the feedforward it gave, not a frozen one.
    m = DiscreteMBC(plant_sched, period_s=0.1)
    a = math.exp(-0.1 * 0.1)
    delta, ff = np.zeros(2), (0.0, math.radians(-3.0))
    for _ in range(300):
        u = m.update(0.0, 0.0, delta, 20.0, feedforward=ff)
        delta = a * delta + (1 - a) * u
    for _ in range(300):
        u = m.update(0.0, 0.0, delta, 20.0)
        delta = a * delta + (1 - a) * u
    assert np.allclose(delta, m.ff_lag, atol=1e-9) and abs(m.ff_lag[1]) < abs(ff[1])
    assert np.allclose(u, 0.0, atol=1e-9)
