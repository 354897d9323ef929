"""Linearization of the nonlinear plant vs the thesis's poles, zeros and singular values.

Thesis values: Tables 2.2 (20 kt poles), 2.3 (20 kt zeros), D.2 (10 kt), E.2 (5 kt); the plant is
linearized at the thesis trim speeds u0 = 33.33, 16.7, 8.81 ft/s (its "20, 10, 5 kt").
"""

import numpy as np
import pytest

from sub_sim.identify import THESIS_POLES, THESIS_ZEROS, match_errors, sv_db, thesis_sv_refs
from sub_sim.linearize import linearize, poles_zeros
from sub_sim.plant import NonlinearPlant
from sub_sim.thesis_models import THESIS_U0_FPS, thesis_model
from sub_sim.units import fps_to_kt

TOL = {20.0: 0.05, 10.0: 0.10, 5.0: 0.10}  # issue 2 tolerances
NMP = {20.0: 0.48846, 10.0: 0.2412065619, 5.0: 0.1153794658}  # Tables 2.3, D.2, E.2


@pytest.fixture(scope="module", params=[False, True], ids=["default", "vortex"])
def models(request):
    pl = NonlinearPlant(vortex=request.param)
    return {s: linearize(pl, fps_to_kt(THESIS_U0_FPS[s])) for s in (5.0, 10.0, 20.0)}


@pytest.mark.parametrize("speed", [20.0, 10.0, 5.0])
def test_plant_poles_match_thesis_table_within_tolerance(models, speed):
    p, _ = poles_zeros(models[speed])
    pairs, err = match_errors(p, THESIS_POLES[speed])
    for (ref, got), e in zip(pairs, err):
        if abs(ref) < 1e-6:
            assert abs(got) < 1e-4, f"{speed} kt free integrator at {got} (thesis 0)"
        else:
            assert e < TOL[speed], (
                f"{speed} kt pole {got:.6f} vs thesis {ref:.6f}: {100 * e:.2f}% > {100 * TOL[speed]}%"
            )


@pytest.mark.parametrize("speed", [20.0, 10.0, 5.0])
def test_plant_zeros_match_thesis_including_nonminimum_phase_zero(models, speed):
    _, z = poles_zeros(models[speed])
    assert len(z) == 6, f"{speed} kt: {len(z)} finite zeros {z}"
    pairs, err = match_errors(z, THESIS_ZEROS[speed])
    for (ref, got), e in zip(pairs, err):
        assert e < TOL[speed], f"{speed} kt zero {got:.6f} vs thesis {ref:.6f}: {100 * e:.2f}%"
    nmp = max(z.real)
    assert abs(nmp - NMP[speed]) / NMP[speed] < TOL[speed], f"{speed} kt NMP zero {nmp:.5f} vs {NMP[speed]}"


@pytest.mark.parametrize("speed", [20.0, 10.0, 5.0])
def test_plant_singular_values_within_3_db_of_corrected_thesis_model(models, speed):
    lm = models[speed]
    ref = thesis_sv_refs()[speed]
    sv = sv_db(lm.A, lm.B[:, [0, 2]], lm.C)
    d = np.abs(sv - ref).max()
    assert d < 3.0, f"{speed} kt: max singular-value deviation {d:.2f} dB over 0.003..1 rad/s"


def test_linearize_returns_thesis_shapes_order_and_kinematic_entries(models):
    lm = models[20.0]
    assert lm.A.shape == (10, 10) and lm.B.shape == (10, 3) and lm.C.shape == (2, 10)
    assert lm.states[8] == "psi" and lm.states[9] == "z"
    assert abs(lm.A[9, 7] + THESIS_U0_FPS[20.0]) < 1e-6, f"z-theta entry {lm.A[9, 7]} (thesis -33.33)"
    assert np.allclose(lm.A[:, 8:10], 0.0, atol=1e-9), "nothing depends on psi or z"


def test_linearized_b_matrix_matches_table_c2_within_3_percent(models):
    B = models[20.0].B
    Bt = thesis_model(20.0).B
    for i, j in [(2, 0), (4, 0), (2, 1), (4, 1), (1, 2), (3, 2), (5, 2)]:
        e = abs(B[i, j] - Bt[i, j]) / abs(Bt[i, j])
        assert e < 0.03, f"B({i + 1},{j + 1}) = {B[i, j]:.5g} vs Table C.2 {Bt[i, j]:.5g} ({100 * e:.1f}%)"


def test_thesis_trim_speed_kt_gives_the_thesis_trim_speeds():
    from sub_sim.linearize import thesis_trim_speed_kt
    from sub_sim.units import kt_to_fps

    assert abs(kt_to_fps(thesis_trim_speed_kt(20)) - 33.3301) < 1e-9
    with pytest.raises(ValueError, match="15"):
        thesis_trim_speed_kt(15)


def test_figure_2_2_rate_perturbation_nonlinear_stays_close_to_linear_for_30s():
    """Thesis Figure 2.2: q = r = 0.01 rad/s at 20 kt, 'close agreement' of linear and nonlinear."""
    from sub_sim.cli import perturbation_check

    d = perturbation_check(NonlinearPlant())
    assert d["psi_deg"] < 1.0 and d["z_ft"] < 1.5 and d["theta_deg"] < 0.5, f"30 s differences {d}"
