"""MIMO margins (eqs. 3.8-3.13), crossovers, poles and zeros against the thesis."""

import numpy as np
import pytest

from sub_sim import thesis_tables as T
from sub_autopilot.design import analysis as an
from sub_autopilot.design.pipeline import THESIS, scheduled_margins, thesis_designs
from sub_autopilot.schedule import GainSchedule


@pytest.fixture(scope="module")
def designs():
    return thesis_designs(analysis=False)


@pytest.fixture(scope="module")
def schedule(designs):
    return GainSchedule(designs.values())


def test_margin_formulas_invert_the_thesis_gain_margin():
    # Section 4.6: GM [-4.73, 11.2] dB <=> alpha = 1 - 10^(-4.73/20) ... consistent both ends,
    # and that alpha gives PM = acos(1 - alpha^2/2) = 42.4 deg, not the printed 41.5.
    alpha = 1.0 / 10 ** (-4.73 / 20) - 1.0  # from 1/(1+alpha) = -4.73 dB
    m = an.additive_margins(alpha)
    assert m["gm_db"][0] == pytest.approx(-4.73, abs=1e-9)
    assert m["gm_db"][1] == pytest.approx(11.2, abs=0.1), m
    assert m["pm_deg"] == pytest.approx(42.4, abs=0.1), m
    mult = an.multiplicative_margins(1.0)
    assert mult["gm_db"][0] == float("-inf") and mult["gm_db"][1] == pytest.approx(6.02, abs=0.01)
    assert mult["pm_deg"] == pytest.approx(60.0, abs=1e-9)


@pytest.mark.parametrize("speed", [20.0, 10.0, 5.0])
def test_additive_margins_match_the_thesis(designs, speed):
    ref = THESIS["margins"][speed]  # sections 4.6 / 5.3 / 5.4
    m = designs[speed].margins
    lo, hi = m["additive_gm_db"]
    # 5 kt lower bound is printed rounded to the integer ("-4 dB"): within the rounding, 0.5 dB.
    lo_tol = 0.5 if speed == 5.0 else 0.1
    assert lo == pytest.approx(ref["additive_gm_db"][0], abs=lo_tol), f"{speed} kt GM lo {lo:.3f} dB"
    assert hi == pytest.approx(ref["additive_gm_db"][1], abs=0.1), f"{speed} kt GM hi {hi:.3f} dB"
    # PM: thesis 41.5 at 20 kt contradicts its GM (which implies 42.4); compare with the GM-implied value there.
    pm_ref = 42.4 if speed == 20.0 else ref["additive_pm_deg"]
    assert m["additive_pm_deg"] == pytest.approx(pm_ref, abs=1.0), f"{speed} kt PM {m['additive_pm_deg']:.2f}"


@pytest.mark.parametrize("speed", [20.0, 10.0, 5.0])
def test_multiplicative_margins_are_minus_inf_6db_and_60deg(designs, speed):
    m = designs[speed].margins  # thesis: [-inf, 6 dB], +-60 deg at every speed
    assert m["multiplicative_gm_db"][0] < -100.0, m
    assert m["multiplicative_gm_db"][1] == pytest.approx(6.0, abs=0.1), m
    assert m["multiplicative_pm_deg"] == pytest.approx(60.0, abs=1.0), m


@pytest.mark.parametrize("speed", [7.0, 15.0])
def test_interpolated_compensator_margins_match_section_5_5_1(schedule, speed):
    ref = THESIS["margins"][speed]  # 7 kt: [-4.26, 8.69] dB, 36.9 deg; 15 kt: [-4.64, 10.64], 41.4
    m = scheduled_margins(schedule, speed)
    assert m["stable"], m
    lo, hi = m["additive_gm_db"]
    assert lo == pytest.approx(ref["additive_gm_db"][0], abs=0.1), f"{speed} kt GM lo {lo:.3f}"
    assert hi == pytest.approx(ref["additive_gm_db"][1], abs=0.1), f"{speed} kt GM hi {hi:.3f}"
    assert m["additive_pm_deg"] == pytest.approx(ref["additive_pm_deg"], abs=1.0)
    assert m["multiplicative_gm_db"][0] < -100.0 and m["multiplicative_gm_db"][1] == pytest.approx(6.0, abs=0.1)
    assert m["multiplicative_pm_deg"] == pytest.approx(60.0, abs=1.0)


def test_loop_crossover_and_dc_gain_at_20kt(designs):
    d = designs[20.0]
    loop = an.loop_ss(d.A, d.B, d.C, d.G, d.H)
    xo = an.crossovers(loop)
    # Section 4.6: crossover "approximately .065 rad/s"; DC gains 55 dB at 1e-4 rad/s.
    assert all(0.055 <= w <= 0.075 for w in xo), f"crossovers {xo} rad/s (thesis ~0.065)"
    dc = 20 * np.log10(an.singular_values(loop, [1e-4])[0])
    assert np.all(np.abs(dc - 55.0) < 2.0), f"sigma(T) at 1e-4 rad/s {dc} dB (thesis 55 dB)"


def test_plant_crossovers_at_20kt(designs):
    d = designs[20.0]
    plant = an.plant_ss(d.A[:10, :10], d.A[:10, 10:], d.C[:, :10])
    xo = an.crossovers(plant)
    # Section 2.4.6: about 1.0 and 0.13 rad/s; augmented (4.4.3) 0.48 and 0.1.
    assert xo[0] == pytest.approx(1.0, rel=0.05) and xo[1] == pytest.approx(0.13, rel=0.05), xo
    xa = an.crossovers(an.plant_ss(d.A, d.B, d.C))
    assert xa[0] == pytest.approx(0.48, rel=0.05) and xa[1] == pytest.approx(0.10, rel=0.05), xa


def test_filter_loop_crosses_over_at_0p1(designs):
    # Section 4.6: with L = 0.1 C', G_KF crosses over at 0.1 rad/s.
    for s, d in designs.items():
        xo = an.crossovers(an.kf_ss(d.A, d.C, d.H))
        assert np.allclose(xo, 0.1, rtol=0.02), f"{s} kt: {xo}"


def _match(computed, printed, rtol):
    computed = list(np.asarray(computed, complex))
    worst = 0.0
    for p in printed:
        k = int(np.argmin([abs(c - p) for c in computed]))
        worst = max(worst, abs(computed[k] - p) / max(abs(p), 1e-3))
        computed.pop(k)
    return worst


@pytest.mark.parametrize(
    "speed,poles,zeros,rtol",
    [
        (20.0, T.POLES20, T.ZEROS20, 0.005),  # Tables 2.2 / 2.3
        (10.0, T.POLES10, T.ZEROS10, 0.02),  # Table D.2 (3-digit model data)
        (5.0, T.POLES5, T.ZEROS5, 0.04),  # Table E.2 (slowest pole 3.7 % off, OCR-CORRECTIONS.md)
    ],
)
def test_poles_and_zeros_match_the_tables(designs, speed, poles, zeros, rtol):
    d = designs[speed]
    A = d.A if len(poles) == 12 else d.A[:10, :10]
    worst_p = _match(np.linalg.eigvals(A), poles, rtol)
    worst_z = _match(an.transmission_zeros(d.A, d.B, d.C), zeros, rtol)
    assert worst_p <= rtol and worst_z <= rtol, f"{speed} kt: worst pole {worst_p:.4f}, zero {worst_z:.4f}"


def test_models_are_controllable_and_observable(designs):
    for s, d in designs.items():
        r = an.ranks(d.A, d.B, d.C)
        assert r["controllability"] == 12 and r["observability"] == 12, f"{s} kt {r}"


def test_margin_formulas_at_their_limits():
    # alpha >= 1: no upper gain limit; alpha >= 2: any phase. beta < 1: finite lower gain margin.
    assert an.additive_margins(1.0)["gm_db"][1] == float("inf")
    assert an.additive_margins(2.5)["pm_deg"] == 180.0
    m = an.multiplicative_margins(0.5)
    assert m["gm_db"][0] == pytest.approx(20 * np.log10(0.5)) and m["gm_db"][1] == pytest.approx(20 * np.log10(1.5))
    assert m["pm_deg"] == pytest.approx(np.degrees(np.arccos(1 - 0.125)))


def test_crossovers_of_a_known_system():
    import control as ct

    # 0.5 / s crosses 0 dB at 0.5 rad/s; 0.5 / (s + 1) never reaches 0 dB.
    assert an.crossovers(ct.tf([0.5], [1, 0])) == [pytest.approx(0.5, rel=1e-6)]
    assert an.crossovers(ct.tf([0.5], [1, 1])) == [None]
