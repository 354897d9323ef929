"""Fine speed grid (every 0.5 kt, 5-30 kt) of the scheduled compensator: stable, margins everywhere."""

import pytest

from sub_autopilot.design.pipeline import grid_table, thesis_schedule


@pytest.fixture(scope="module")
def rows():
    return grid_table(thesis_schedule(), lo=5.0, hi=30.0, step=0.5)


def test_grid_covers_5_to_30_kt_every_half_knot(rows):
    speeds = [r["speed_kt"] for r in rows]
    assert speeds[0] == 5.0 and speeds[-1] == 30.0 and len(speeds) == 51
    assert all(r["clamped"] == (r["speed_kt"] > 20.0) for r in rows)


def test_scheduled_loop_is_stable_at_every_grid_speed(rows):
    unstable = [(r["speed_kt"], r["max_real_pole"]) for r in rows if not r["stable"]]
    assert not unstable, f"unstable at {unstable}"


def test_margins_stay_between_the_5_and_20_kt_designs(rows):
    # Thesis: 5 kt [-4.0, 7.95] dB / 34.9 deg ... 20 kt [-4.73, 11.2] dB / 42 deg; the interpolated
    # compensator never falls below the 5 kt design's margins.
    worst = min(rows, key=lambda r: r["alpha"])
    assert worst["speed_kt"] == 5.0, f"smallest alpha {worst['alpha']:.3f} at {worst['speed_kt']} kt"
    for r in rows:
        assert r["additive_pm_deg"] > 34.0, r
        assert r["multiplicative_gm_db"][1] == pytest.approx(6.02, abs=0.05), r
        assert r["multiplicative_pm_deg"] == pytest.approx(60.0, abs=0.5), r
        xo = r["loop_crossover_rad_s"]
        assert all(0.02 < w < 0.13 for w in xo), f"{r['speed_kt']} kt crossovers {xo}"
