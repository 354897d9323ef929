"""Open-loop nonlinear anchors of thesis section 2.3.6 (20 kt, surfaces held 100 s from trim)."""

import pytest

from sub_sim.identify import anchor_figures, anchor_runs
from sub_sim.plant import NonlinearPlant


@pytest.fixture(scope="module", params=[False, True], ids=["default", "vortex"])
def figs(request):
    return anchor_figures(anchor_runs(NonlinearPlant(vortex=request.param)))


@pytest.mark.parametrize("key, thesis", [("rudder_psi_deg", -60.0), ("rudder_z_ft", 47.0), ("sternplane_z_ft", 574.0)])
def test_nonlinear_100s_response_within_15_percent_of_thesis_anchor(figs, key, thesis):
    got = figs[key]
    assert abs(got - thesis) <= 0.15 * abs(thesis), f"{key}: {got:.2f} vs thesis {thesis} (section 2.3.6)"


def test_sternplane_run_keeps_heading_essentially_zero(figs):
    """Thesis: psi(100) .0045 deg nonlinear, -.0013 deg linear."""
    assert abs(figs["sternplane_psi_deg"]) < 0.05, f"psi(100)={figs['sternplane_psi_deg']:.4f} deg"


def test_first_30s_stay_within_2_deg_and_1p5_ft_of_corrected_linear_model(figs):
    """Thesis: within 1.5 deg and 1 ft up to 30 s; issue 2 tolerance 2 deg, 1.5 ft."""
    assert figs["d30_rudder_psi_deg"] < 2.0, f"rudder psi diff {figs['d30_rudder_psi_deg']:.2f} deg"
    assert figs["d30_rudder_z_ft"] < 1.5, f"rudder z diff {figs['d30_rudder_z_ft']:.2f} ft"
    assert figs["d30_sternplane_z_ft"] < 1.5, f"sternplane z diff {figs['d30_sternplane_z_ft']:.2f} ft"


def test_corrected_linear_model_reproduces_thesis_linear_figures(figs):
    """Thesis linear run: psi(100) = -103 deg, z = -0.16 ft (rudder); the corrected matrices give ~663 ft."""
    assert abs(figs["lin_rudder_psi_deg"] + 103.0) < 1.0, figs["lin_rudder_psi_deg"]
    assert abs(figs["lin_rudder_z_ft"] + 0.16) < 0.05, figs["lin_rudder_z_ft"]
    assert abs(figs["lin_sternplane_z_ft"] - 663.0) < 5.0, figs["lin_sternplane_z_ft"]
