"""Linear closed-loop step at 20 kt (section 4.7.4) and the discrete compensator against the continuous one."""

import numpy as np
import pytest

from sub_autopilot.design import closed_loop as cl
from sub_autopilot.design.pipeline import THESIS, discrete_vs_continuous, thesis_designs
from sub_autopilot.schedule import GainSchedule, error_limits


@pytest.fixture(scope="module")
def designs():
    return thesis_designs(analysis=False)


@pytest.fixture(scope="module")
def step20(designs):
    d = designs[20.0]
    res = cl.continuous_step(d.A, d.B, d.C, d.G, d.H, limits=error_limits(20.0), t_end=300.0)
    return res, cl.step_metrics(res)


@pytest.mark.parametrize("key", ["heading_settle_s", "depth_settle_s", "max_sternplane_deg", "max_rudder_deg"])
def test_20kt_linear_step_matches_section_4_7_4(step20, key):
    # Thesis (4.7.4): heading within 10 % at 28 s, depth at 54 s; sternplane 16.2 deg near 2 s,
    # rudder 4.5 deg near 7 s (lag outputs). Tolerance 10 %.
    _res, m = step20
    ref = THESIS["step_20kt"][key]
    assert m[key] == pytest.approx(ref, rel=0.10), f"{key}: computed {m[key]:.2f}, thesis {ref}"


def test_20kt_peak_deflection_times(step20):
    _res, m = step20
    assert 1.0 <= m["t_max_sternplane_s"] <= 3.0, f"sternplane peak at {m['t_max_sternplane_s']} s (thesis ~2)"
    assert 5.0 <= m["t_max_rudder_s"] <= 9.0, f"rudder peak at {m['t_max_rudder_s']} s (thesis ~7)"


def test_error_limits_change_the_response(designs):
    # Without the 10 ft limit the depth error of 30 ft drives a much larger sternplane.
    d = designs[20.0]
    free = cl.step_metrics(cl.continuous_step(d.A, d.B, d.C, d.G, d.H, limits=None, t_end=60.0))
    assert free["max_sternplane_deg"] > 2.0 * THESIS["step_20kt"]["max_sternplane_deg"], free


def test_settling_time_definition():
    t = np.linspace(0, 10, 11)
    y = np.array([0, 5, 9.5, 10.5, 11.5, 9.2, 9.95, 10.0, 10.0, 10.0, 10.0])
    # last sample outside +-1 of 10 is t = 4 (11.5); it re-enters between 4 and 5
    assert cl.settling_time(t, y, 10.0) == pytest.approx(4.0 + 0.5 / 0.7, abs=1e-9)
    assert cl.settling_time(t, np.full(11, 10.0), 10.0) == 0.0
    assert cl.settling_time(t, np.zeros(11), 10.0) == float("inf")


@pytest.mark.parametrize("speed", [20.0, 7.0])
def test_discrete_loop_within_1pct_of_continuous(designs, speed):
    # Issue 3: Ts = 0.1 s ZOH compensator vs continuous, step responses within 1 % of the step size.
    sched = GainSchedule(designs.values())
    r = discrete_vs_continuous(sched, speed, period_s=0.1, t_end=300.0)
    assert r["psi_max_diff_pct"] < 1.0 and r["z_max_diff_pct"] < 1.0, r
