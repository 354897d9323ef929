"""Design records (YAML): round trip, validation, shipped records made by the pipeline."""

import os

import numpy as np
import pytest
import yaml

from sub_autopilot.design.pipeline import thesis_designs
from sub_autopilot.design.records import config_dir, load_record, load_schedule_paths, save_record, save_schedule_file


@pytest.fixture(scope="module")
def d20():
    return thesis_designs()[20.0]


def test_round_trip_keeps_every_matrix_and_margin(d20, tmp_path):
    p = save_record(d20, tmp_path / "r.yaml")
    back = load_record(p)
    for name in ("A", "B", "C", "G", "H"):
        assert np.array_equal(getattr(back, name), getattr(d20, name)), name
    assert back.speed_kt == 20.0 and back.params == d20.params
    assert back.margins["multiplicative_gm_db"][0] == float("-inf")
    assert back.margins["additive_gm_db"] == d20.margins["additive_gm_db"]
    assert back.extra["zeros"] == d20.extra["zeros"]


def test_record_is_plain_yaml_with_units(d20, tmp_path):
    p = save_record(d20, tmp_path / "r.yaml")
    data = yaml.safe_load(open(p))
    assert data["format"] == "sub_autopilot.design_record" and data["units"]["outputs"] == ["rad (psi)", "ft (z)"]
    assert len(data["G"]) == 2 and len(data["G"][0]) == 12


@pytest.mark.parametrize(
    "edit,match",
    [
        (lambda d: d.update(format="other"), "not a design record"),
        (lambda d: d.pop("G"), "lacks"),
        (lambda d: d.update(H=[[0.0]]), "Design.H must be"),
        (lambda d: d["G"][0].__setitem__(0, float("nan")), "non-finite"),
    ],
)
def test_malformed_records_are_rejected_naming_the_file(d20, tmp_path, edit, match):
    p = save_record(d20, tmp_path / "bad.yaml")
    data = yaml.safe_load(open(p))
    edit(data)
    yaml.safe_dump(data, open(p, "w"))
    with pytest.raises(ValueError, match=match) as exc:
        load_record(p)
    assert "bad.yaml" in str(exc.value)


@pytest.mark.parametrize("speed", [5, 10, 20])
def test_shipped_thesis_records_are_what_the_pipeline_makes(speed, gain_difference):
    # config/designs/thesis_XXkt.yaml are written by `sub-design schedule --from thesis`.
    rec = load_record(os.path.join(config_dir(), f"thesis_{speed:02d}kt.yaml"))
    fresh = thesis_designs(analysis=False)[float(speed)]
    for name in ("A", "B", "C"):  # the plant model: bit-for-bit up to rounding
        np.testing.assert_allclose(
            getattr(rec, name), getattr(fresh, name), rtol=1e-9, atol=1e-12, err_msg=f"{speed} kt {name}: stale"
        )
    # The gains per channel (rows of G, columns of H): see gain_difference for why not per entry.
    assert gain_difference(rec.G, fresh.G) < 1e-5, f"{speed} kt G: shipped record is stale"
    assert gain_difference(rec.H.T, fresh.H.T) < 1e-5, f"{speed} kt H: shipped record is stale"
    assert rec.margins["additive_gm_db"] == pytest.approx(fresh.margins["additive_gm_db"], abs=1e-6)


def test_schedule_file_lists_records_relative_to_itself(tmp_path, d20):
    p1 = save_record(d20, tmp_path / "a" / "x.yaml")
    sf = save_schedule_file(tmp_path / "a" / "s.yaml", [p1])
    assert yaml.safe_load(open(sf))["records"] == ["x.yaml"]
    assert load_schedule_paths(sf) == [str(tmp_path / "a" / "x.yaml")]
    with open(tmp_path / "empty.yaml", "w") as fh:
        fh.write("records: []\n")
    with pytest.raises(ValueError, match="non-empty"):
        load_schedule_paths(tmp_path / "empty.yaml")
