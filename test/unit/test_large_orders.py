"""Issue 10: the orders a submarine is given every day, through the batch core with the defaults.

Each case failed with the first release (its plant gains without integral action, the thesis's
order handling: ``schedule="plant-noint", order_mode="thesis"``), which the tests show too.
"""

import math

import pytest

from sub_autopilot.analysis.criteria import check, criteria_path, load_criteria
from sub_autopilot.analysis.metrics import run_metrics
from sub_autopilot.analysis.report import verdict
from sub_autopilot.sil import batch, matrix

BEFORE = dict(schedule="plant-noint", order_mode="thesis")


@pytest.fixture(scope="module")
def large():
    return load_criteria(criteria_path("large_orders.yaml"))


def test_90_deg_turn_at_30_kt_keeps_its_depth(large):
    # Before: the boat sank 151 ft (Table 3.3 allows 20 ft above 20 kt).
    m = run_metrics(batch.run("turn_90", speed_kt=30.0))
    assert m["depth_hold_max_deviation_ft"] < 20.0, m["depth_hold_max_deviation_ft"]
    assert m["heading_mean_rate_deg_s"] >= 0.5 and m["heading_overshoot_deg"] <= 5.0, m
    assert verdict(check(m, large)) == "PASS"
    before = run_metrics(batch.run("turn_90", speed_kt=30.0, **BEFORE))
    assert before["depth_hold_max_deviation_ft"] > 100.0, before["depth_hold_max_deviation_ft"]


def test_300_ft_depth_change_at_10_kt_gets_there(large):
    # Before: 44 % short after 900 s, descending at 0.19 ft/s.
    r = batch.run("depth_300", speed_kt=10.0)
    m = run_metrics(r)
    (o,) = [o for o in m["orders"] if o["kind"] == "depth"]
    assert o["mean_rate_10_90"] >= 1.0 and abs(o["error_end"]) < 5.0, o
    assert o["settle_margin_s"] >= 0.0 and m["max_pitch_deg"] <= 15.0, (o, m["max_pitch_deg"])
    assert verdict(check(m, large)) == "PASS"
    before = run_metrics(batch.run("depth_300", speed_kt=10.0, **BEFORE))
    (ob,) = [o for o in before["orders"] if o["kind"] == "depth"]
    assert abs(ob["error_end"]) > 50.0, ob["error_end"]


def test_180_deg_turn_is_fast_and_reported_as_done(large):
    # Before: it followed at 0.3 deg/s and the report said 199.8 % heading error.
    m = run_metrics(batch.run("turn_180", speed_kt=20.0))
    (o,) = [o for o in m["orders"] if o["kind"] == "heading"]
    assert abs(o["change"]) == pytest.approx(180.0, abs=0.5) and abs(o["error_pct_end"]) < 1.0, o
    assert o["mean_rate_10_90"] >= 0.5, o
    assert verdict(check(m, large)) == "PASS"
    before = run_metrics(batch.run("turn_180", speed_kt=20.0, **BEFORE))
    (ob,) = [o for o in before["orders"] if o["kind"] == "heading"]
    assert ob["mean_rate_10_90"] < 0.4 and abs(ob["error_pct_end"]) < 1.0, ob


@pytest.mark.parametrize("speed", [7.0, 8.0])
def test_thesis_step_passes_at_7_and_8_kt(speed):
    # Before: the shipped 300 s step failed the 3 % heading error at 7 and 8 kt; the matrix now
    # runs it to the Table 3.2 time plus 100 s.
    dur = matrix.cell_duration_s("step", speed, 300.0)
    assert dur >= 460.0
    c = matrix.run_cell("step", speed, backend="batch", duration_s=dur)
    assert c.verdict == "PASS", c.failures


def test_the_ci_subset_passes_and_a_misspelt_scenario_is_a_usage_error(tmp_path, capsys):
    assert (
        matrix.main(
            [
                "--backend",
                "batch",
                "--subset",
                "ci",
                "--out",
                str(tmp_path / "ci"),
                "--no-progress",
                "--no-thesis-gains",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "verdict: PASS" in out and "turn_90" in out
    assert (
        matrix.main(["--backend", "batch", "--scenarios", "stepp", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    )
    err = capsys.readouterr().err
    assert "stepp" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_before_after_table_compares_the_shared_cells(tmp_path):
    import json

    a, _ = matrix.run_matrix(
        cases=[("turn_90", 30.0)], backend="batch", out_dir=tmp_path / "a", progress=False, thesis_gains=False
    )
    b, _ = matrix.run_matrix(
        cases=[("turn_90", 30.0)], backend="batch", out_dir=tmp_path / "b", progress=False, thesis_gains=False, **BEFORE
    )
    text = matrix.compare_markdown(
        json.loads((tmp_path / "b" / "matrix.json").read_text()),
        json.loads((tmp_path / "a" / "matrix.json").read_text()),
    )
    assert "| turn_90 | 30 |" in text and "FAIL -> **PASS**" in text
    assert math.isfinite(a.cells[0].metrics["depth_hold_max_deviation_ft"])


@pytest.mark.parametrize("scenario, speed", [("turn_180", 13.3), ("depth_500", 22.5), ("turn_depth", 5.5)])
def test_large_orders_pass_between_the_matrix_speeds(scenario, speed, large):
    # "At any speed from 5 to 30 kt (the matrix speeds and speeds between them)".
    c = matrix.run_cell(scenario, speed, backend="batch", criteria=large)
    assert c.verdict == "PASS", (c.failures, c.error)
