"""Gain schedule of section 5.5: linear interpolation of A, G, H in speed, clamped, continuous."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sub_autopilot.design.pipeline import thesis_designs
from sub_autopilot.design.records import config_dir, load_record
from sub_autopilot.schedule import GainSchedule, error_limits


@pytest.fixture(scope="module")
def designs():
    return thesis_designs(analysis=False)


@pytest.fixture(scope="module")
def sched(designs):
    return GainSchedule(designs.values())


def test_seven_knots_is_two_fifths_from_five_to_ten(sched, designs):
    # Section 5.5: "at two fifths of the difference between the matrices at ten and five knots
    # plus the five knot matrices".
    A, G, H = sched.at(7.0)
    d5, d10 = designs[5.0], designs[10.0]
    np.testing.assert_allclose(A, d5.A + 0.4 * (d10.A - d5.A), rtol=0, atol=1e-12)
    np.testing.assert_allclose(G, d5.G + 0.4 * (d10.G - d5.G), rtol=0, atol=1e-9)
    np.testing.assert_allclose(H, d5.H + 0.4 * (d10.H - d5.H), rtol=0, atol=1e-12)


def test_design_points_are_reproduced_exactly(sched, designs):
    for s, d in designs.items():
        A, G, H = sched.at(s)
        assert np.array_equal(A, d.A) and np.array_equal(G, d.G) and np.array_equal(H, d.H), f"{s} kt"


@pytest.mark.parametrize("speed,used", [(30.0, 20.0), (25.0, 20.0), (2.0, 5.0), (-1.0, 5.0)])
def test_outside_the_schedule_the_nearest_design_is_used(sched, designs, speed, used):
    s, clamped = sched.clamp(speed)
    assert s == used and clamped
    A, G, _ = sched.at(speed)
    assert np.array_equal(G, designs[used].G), f"{speed} kt should use the {used} kt gains"


def test_non_finite_speed_is_rejected(sched):
    with pytest.raises(ValueError, match="nan"):
        sched.at(float("nan"))


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=0.0, max_value=40.0), st.floats(min_value=1e-7, max_value=1e-3))
def test_schedule_is_continuous_in_speed(sched, s, ds):
    # Lipschitz bound from the largest slope between designs: no jumps anywhere, ends included.
    A0, G0, H0 = sched.at(s)
    A1, G1, H1 = sched.at(s + ds)
    slope = max(
        np.max(np.abs(b.G - a.G)) / (b.speed_kt - a.speed_kt) for a, b in zip(sched.designs[:-1], sched.designs[1:])
    )
    assert np.max(np.abs(G1 - G0)) <= slope * ds * (1 + 1e-9) + 1e-9, (s, ds)


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=5.0, max_value=20.0))
def test_interpolated_gains_lie_between_neighbours(sched, s):
    i, w = sched.bracket(s)
    assert 0.0 <= w <= 1.0
    _, G, _ = sched.at(s)
    lo = np.minimum(sched.designs[i].G, sched.designs[i + 1].G)
    hi = np.maximum(sched.designs[i].G, sched.designs[i + 1].G)
    assert np.all(G >= lo - 1e-9) and np.all(G <= hi + 1e-9)


def test_mismatched_input_matrix_is_rejected(designs):
    d = thesis_designs(analysis=False)[10.0]
    d.B = 2.0 * d.B
    with pytest.raises(ValueError, match="different B"):
        GainSchedule([designs[5.0], d])


def test_duplicate_speeds_are_rejected(designs):
    with pytest.raises(ValueError, match="distinct"):
        GainSchedule([designs[5.0], designs[5.0]])


@pytest.mark.parametrize(
    "speed,psi_deg,z_ft",
    [(20.0, 10.0, 10.0), (15.0, 10.0, 10.0), (14.99, 5.0, 4.0), (5.0, 5.0, 4.0), (30.0, 10.0, 10.0)],
)
def test_error_limits_follow_the_thesis(speed, psi_deg, z_ft):
    # Sections 4.7.3 and 5.5: 10 deg / 10 ft at 15 kt and above, 5 deg / 4 ft below.
    lp, lz = error_limits(speed)
    assert lp == pytest.approx(math.radians(psi_deg)) and lz == z_ft


def test_shipped_thesis_records_load_as_a_schedule(designs):
    paths = [os.path.join(config_dir(), f"thesis_{s:02d}kt.yaml") for s in (5, 10, 20)]
    sched = GainSchedule.from_records(paths)
    assert sched.speed_range_kt == (5.0, 20.0)
    # The schedule flies exactly the records' gains (that the records are what the pipeline
    # makes is test_design_records.py's).
    for s, d in designs.items():
        _, G, H = sched.at(s)
        rec = load_record(os.path.join(config_dir(), f"thesis_{int(s):02d}kt.yaml"))
        np.testing.assert_array_equal(G, rec.G, err_msg=f"{s} kt: the schedule's G is not its record's")
        np.testing.assert_array_equal(H, rec.H, err_msg=f"{s} kt: the schedule's H is not its record's")


def test_default_schedule_loads():
    sched = GainSchedule.default()
    lo, hi = sched.speed_range_kt
    assert lo <= 5.0 and hi >= 20.0, sched.speeds_kt


def test_trim_deflections_are_interpolated_from_the_records(designs):
    d5, d10 = thesis_designs(analysis=False)[5.0], thesis_designs(analysis=False)[10.0]
    d5.trim = {"u0": [0.01, 0.0, -0.02]}
    d10.trim = {"u0": [0.03, 0.0, 0.02]}
    s = GainSchedule([d5, d10])
    np.testing.assert_allclose(s.trim_deflections(7.0), [0.018, 0.0, -0.004], atol=1e-15)
    np.testing.assert_allclose(s.trim_deflections(12.0), [0.03, 0.0, 0.02])


def test_from_records_takes_one_design_record_as_a_schedule_of_one_design():
    import os
    from sub_autopilot.design.records import config_dir

    rec = os.path.join(config_dir(), "thesis_20kt.yaml")
    for arg in (rec, [rec]):
        s = GainSchedule.from_records(arg)
        assert s.speeds_kt == (20.0,)
    sch = GainSchedule.from_records([os.path.join(config_dir(), "thesis_schedule.yaml")])
    assert sch.speeds_kt == (5.0, 10.0, 20.0)
