"""LQG/LTR design from the corrected thesis models: augmentation, H, G against Tables C.4, D.3, E.3."""

import numpy as np
import pytest

from sub_sim.thesis_models import thesis_model
from sub_autopilot.design.ltr import augment, design_ltr, design_from_matrices
from sub_autopilot.design.pipeline import THESIS_GAINS, thesis_designs


@pytest.fixture(scope="module")
def designs():
    return thesis_designs(analysis=False)


def test_augmentation_puts_lags_after_the_plant_and_drops_fairwater():
    m = thesis_model(20.0)
    A, B, C = augment(m, lag_rad_s=0.1)
    assert A.shape == (12, 12) and B.shape == (12, 2) and C.shape == (2, 12)
    np.testing.assert_array_equal(A[:10, :10], m.A)
    np.testing.assert_array_equal(A[:10, 10], m.B[:, 0])  # sternplane column
    np.testing.assert_array_equal(A[:10, 11], m.B[:, 2])  # rudder column
    np.testing.assert_array_equal(A[10:, 10:], -0.1 * np.eye(2))
    np.testing.assert_array_equal(B[10:, :], 0.1 * np.eye(2))
    assert not B[:10].any() and not C[:, 10:].any()
    # Section 4.4.3: augmentation adds two poles at -0.1 and keeps the transmission zeros.
    ev = np.linalg.eigvals(A)
    assert np.sum(np.isclose(ev, -0.1, atol=1e-9)) >= 2, f"poles {np.sort_complex(ev)}"


def test_augment_rejects_a_non_positive_lag():
    with pytest.raises(ValueError, match="-0.1"):
        augment(thesis_model(20.0), lag_rad_s=-0.1)


@pytest.mark.parametrize("speed", [5.0, 10.0, 20.0])
def test_filter_gain_is_0p1_C_transpose(designs, speed):
    # Tables C.4, D.3, E.3 print H(9,1) = H(10,2) = 0.100 and ~1e-15 elsewhere.
    H = designs[speed].H
    err = np.max(np.abs(H - 0.1 * designs[speed].C.T))
    assert err < 1e-9, f"{speed} kt: max |H - 0.1 C'| = {err:.3e}\nH = {H}"


@pytest.mark.parametrize("speed", [5.0, 10.0, 20.0])
def test_integral_gains_are_sqrt_q_with_psi_in_radians(designs, speed):
    # Tables C.4 / D.3 / E.3: G(1,10) = +sqrt(q), G(2,9) = -sqrt(q) (10, 17.3, 10).
    q = designs[speed].params["q"]
    G = designs[speed].G
    assert G[0, 9] == pytest.approx(np.sqrt(q), rel=1e-5), f"G(1,10) = {G[0, 9]}"
    assert G[1, 8] == pytest.approx(-np.sqrt(q), rel=1e-5), f"G(2,9) = {G[1, 8]}"


def test_designing_with_psi_in_degrees_does_not_reproduce_the_thesis():
    # The psi unit convention matters: with psi in degrees in C, the 20 kt design loses the
    # thesis's G(2,9) = -10 per rad and its additive GM [-4.73, 11.2] dB (Table C.4, section 4.6).
    A, B, C = augment(thesis_model(20.0))
    Cdeg = np.diag([np.degrees(1.0), 1.0]) @ C
    d = design_from_matrices(A, B, Cdeg, 20.0, q=100.0)
    g29_per_rad = d.G[1, 8]
    assert abs(g29_per_rad - (-10.0)) > 100.0, f"G(2,9) with psi in deg: {g29_per_rad}"
    lo, hi = d.margins["additive_gm_db"]
    assert abs(hi - 11.2) > 1.0, f"upper additive GM with psi in deg: {hi:.2f} dB"


@pytest.mark.parametrize("speed,tol", [(20.0, 0.02), (10.0, 0.05), (5.0, 0.05)])
def test_gains_match_the_thesis_tables(designs, speed, tol):
    # 20 kt Table C.4 large entries within 2 %; D.3 and E.3 legible large entries within 5 %.
    # Probable OCR misreads carry their probable reading (OCR-CORRECTIONS.md); entries the
    # corrected model cannot settle (THESIS_GAINS[...]['unresolved']) are excluded here.
    ref = THESIS_GAINS[speed]
    G = designs[speed].G
    bad = []
    for (i, j), val in ref["G"].items():
        if (i, j) in ref["unresolved"]:
            continue
        got = G[i - 1, j - 1]
        if abs(got - val) > tol * abs(val):
            bad.append(f"G({i},{j}) thesis {val} computed {got:.4g}")
    assert not bad, f"{speed} kt Table {ref['table']} outside {tol:.0%}: " + "; ".join(bad)


def test_design_parameters_are_validated():
    m = thesis_model(20.0)
    with pytest.raises(ValueError, match="mu"):
        design_ltr(m, mu=0.0)
    with pytest.raises(ValueError, match="q must be positive"):
        design_ltr(m, q=-1.0)
    with pytest.raises(ValueError, match="theta"):
        design_ltr(m, theta=[[1.0, 2.0], [2.0, 1.0]])


def test_closed_loop_and_filter_poles_are_stable(designs):
    for s, d in designs.items():
        ctrl = np.linalg.eigvals(d.A - d.B @ d.G)
        filt = np.linalg.eigvals(d.A - d.H @ d.C)
        assert ctrl.real.max() < 0 and filt.real.max() < 0, f"{s} kt: {ctrl.real.max()}, {filt.real.max()}"
