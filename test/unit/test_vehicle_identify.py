"""Coefficient files: provenance of every number, and the identification steps that are quick."""

import numpy as np
import pytest
import yaml

from sub_sim import identify
from sub_sim.vehicle import DEFAULT_VEHICLE_PATH, load_vehicle
from sub_sim.plant import DEFAULT_VORTEX_VEHICLE_PATH
from sub_sim.thesis_models import thesis_model


@pytest.mark.parametrize("path", [DEFAULT_VEHICLE_PATH, DEFAULT_VORTEX_VEHICLE_PATH])
def test_every_coefficient_in_vehicle_file_has_a_source(path):
    doc = yaml.safe_load(open(path))
    missing = []
    for section in ("constants", "mass", "added_mass", "linear", "propulsion", "nonlinear", "crossflow", "vortex"):
        for k, e in doc[section].items():
            if not (isinstance(e, dict) and "value" in e and len(str(e.get("source", ""))) > 10):
                missing.append(f"{section}.{k}")
    assert not missing, f"{path.name}: no provenance for {missing}"
    assert len(doc["stations"]["source"]) > 20


def test_mass_matrix_solution_reproduces_thesis_structural_ratios():
    suboff, nps = identify._load(identify.SUBOFF), identify._load(identify.NPS)
    mass, res, targets = identify.mass_properties(suboff, nps)
    assert res < 1e-9, f"ratio residual {res}"
    Mi = np.linalg.inv(load_vehicle().mass_matrix())
    A20 = thesis_model(20.0).A
    assert abs(Mi[1, 3] / Mi[3, 3] - A20[1, 6] / A20[3, 6]) < 1e-6, "sway-roll ratio (-0.81 ft)"
    assert abs(Mi[2, 4] / Mi[4, 4] - A20[2, 7] / A20[4, 7]) < 1e-6, "heave-pitch ratio (-3.03 ft)"


def test_shipped_file_mass_properties_equal_a_fresh_step_1():
    suboff, nps = identify._load(identify.SUBOFF), identify._load(identify.NPS)
    mass, _, _ = identify.mass_properties(suboff, nps)
    v = load_vehicle()
    for k, e in mass.items():
        assert abs(v.c[k] - e["value"]) <= 1e-9 * max(1.0, abs(e["value"])), f"{k}: file {v.c[k]} vs {e['value']}"


def test_vehicle_is_ssn_sized_and_neutrally_buoyant():
    v = load_vehicle()
    tons = v.weight_lbf / 2240.0
    assert 6000 < tons < 8000, f"displacement {tons:.0f} long tons"
    assert 0.5 < v.c["BG_ft"] < 1.0, f"BG {v.c['BG_ft']} ft (thesis matrices imply ~0.745 ft)"


def test_load_vehicle_names_missing_coefficient(tmp_path):
    doc = yaml.safe_load(open(DEFAULT_VEHICLE_PATH))
    del doc["linear"]["Nr"]
    p = tmp_path / "v.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(KeyError, match="Nr"):
        load_vehicle(p)
