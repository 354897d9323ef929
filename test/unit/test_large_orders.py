"""Issue 10: the orders a submarine is given every day, through the batch core with the defaults.

Each case failed with the first release (its plant gains without integral action, the thesis's
order handling: ``schedule="plant-noint", order_mode="thesis"``), which the tests show too.
"""

import contextlib
import io
import json
import math

import pytest

from sub_autopilot.analysis.criteria import check, criteria_path, load_criteria
from sub_autopilot.analysis.metrics import run_metrics
from sub_autopilot.analysis.report import verdict
from sub_autopilot.sil import batch, matrix

BEFORE = dict(schedule="plant-noint", order_mode="thesis")
# The module's ci matrix fixture flies six cells (96 s on two idle cores): beside scripts/load.sh
# (four CPU burners and a writer) it passed pytest.ini's 300 s hang guard, which erred its 7 tests.
pytestmark = pytest.mark.timeout(1500)


@pytest.fixture(scope="module")
def large():
    return load_criteria(criteria_path("large_orders.yaml"))


@pytest.fixture(scope="module")
def ci(tmp_path_factory):
    """The ``--subset ci`` matrix through the CLI, once: (exit code, stdout, {(scenario, kt): cell}).

    Its cells are the default runs the tests below judge (each flown once for the module)."""
    out = tmp_path_factory.mktemp("ci")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = matrix.main(
            ["--backend", "batch", "--subset", "ci", "--out", str(out), "--no-progress", "--no-thesis-gains"]
        )
    doc = json.loads((out / "matrix.json").read_text())
    return rc, buf.getvalue(), doc, {(c["scenario"], float(c["speed_kt"])): c for c in doc["cells"]}


@pytest.fixture(scope="module")
def before_turn_90(tmp_path_factory):
    """turn_90 at 30 kt with the first release's gains and order mode: (matrix.json, metrics)."""
    out = tmp_path_factory.mktemp("before")
    res, _ = matrix.run_matrix(
        cases=[("turn_90", 30.0)], backend="batch", out_dir=out, progress=False, thesis_gains=False, **BEFORE
    )
    return json.loads((out / "matrix.json").read_text()), res.cells[0].metrics


def test_90_deg_turn_at_30_kt_keeps_its_depth(ci, large, before_turn_90):
    # Before: the boat sank 151 ft (Table 3.3 allows 20 ft above 20 kt).
    cell = ci[3][("turn_90", 30.0)]
    m = cell["metrics"]
    assert m["depth_hold_max_deviation_ft"] < 20.0, m["depth_hold_max_deviation_ft"]
    assert m["heading_mean_rate_deg_s"] >= 0.5 and m["heading_overshoot_deg"] <= 5.0, m
    assert cell["verdict"] == verdict(check(m, large)) == "PASS"
    before = before_turn_90[1]
    assert before["depth_hold_max_deviation_ft"] > 100.0, before["depth_hold_max_deviation_ft"]


def test_300_ft_depth_change_at_10_kt_gets_there(ci, large):
    # Before: 44 % short after 900 s, descending at 0.19 ft/s.
    cell = ci[3][("depth_300", 10.0)]
    m = cell["metrics"]
    (o,) = [o for o in m["orders"] if o["kind"] == "depth"]
    assert o["mean_rate_10_90"] >= 1.0 and abs(o["error_end"]) < 5.0, o
    assert o["settle_margin_s"] >= 0.0 and m["max_pitch_deg"] <= 15.0, (o, m["max_pitch_deg"])
    assert cell["verdict"] == verdict(check(m, large)) == "PASS"
    before = run_metrics(batch.run("depth_300", speed_kt=10.0, **BEFORE))
    (ob,) = [o for o in before["orders"] if o["kind"] == "depth"]
    assert abs(ob["error_end"]) > 50.0, ob["error_end"]
    assert verdict(check(before, large)) == "FAIL"


def test_180_deg_turn_is_fast_and_reported_as_done(ci, large):
    # Before: it followed at 0.3 deg/s and the report said 199.8 % heading error.
    cell = ci[3][("turn_180", 20.0)]
    m = cell["metrics"]
    (o,) = [o for o in m["orders"] if o["kind"] == "heading"]
    assert abs(o["change"]) == pytest.approx(180.0, abs=0.5) and abs(o["error_pct_end"]) < 1.0, o
    assert o["mean_rate_10_90"] >= 0.5, o
    assert cell["verdict"] == verdict(check(m, large)) == "PASS"
    before = run_metrics(batch.run("turn_180", speed_kt=20.0, **BEFORE))
    (ob,) = [o for o in before["orders"] if o["kind"] == "heading"]
    assert ob["mean_rate_10_90"] < 0.4 and abs(ob["error_pct_end"]) < 1.0, ob


@pytest.mark.parametrize("speed", [7.0, 8.0])
def test_thesis_step_passes_at_7_and_8_kt(speed, ci):
    # Before: the shipped 300 s step failed the 3 % heading error at 7 and 8 kt; the matrix now
    # runs it to the Table 3.2 time plus 100 s.
    dur = matrix.cell_duration_s("step", speed, 300.0)
    assert dur >= 460.0
    if (("step", speed)) in ci[3]:  # 7 kt is a cell of the ci subset
        c = ci[3][("step", speed)]
        assert c["duration_s"] == dur and c["verdict"] == "PASS", c.get("failures")
        return
    c = matrix.run_cell("step", speed, backend="batch", duration_s=dur)
    assert c.verdict == "PASS", c.failures


def test_the_ci_subset_passes_and_a_misspelt_scenario_is_a_usage_error(ci, tmp_path, capsys):
    rc, out, _, cells = ci
    assert rc == 0
    assert "verdict: PASS" in out and "turn_90" in out
    assert set(cells) == {(s, float(v)) for s, v in matrix.SUBSETS["ci"]}
    assert all(c["verdict"] == "PASS" for c in cells.values()), {k: c["verdict"] for k, c in cells.items()}
    assert (
        matrix.main(["--backend", "batch", "--scenarios", "stepp", "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    )
    err = capsys.readouterr().err
    assert "stepp" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_before_after_table_compares_the_shared_cells(ci, before_turn_90):
    text = matrix.compare_markdown(before_turn_90[0], ci[2])
    assert "| turn_90 | 30 |" in text and "FAIL -> **PASS**" in text
    assert math.isfinite(ci[3][("turn_90", 30.0)]["metrics"]["depth_hold_max_deviation_ft"])


@pytest.mark.parametrize("scenario, speed", [("turn_180", 13.3), ("depth_500", 22.5), ("turn_depth", 5.5)])
def test_large_orders_pass_between_the_matrix_speeds(scenario, speed, large):
    # "At any speed from 5 to 30 kt (the matrix speeds and speeds between them)".
    c = matrix.run_cell(scenario, speed, backend="batch", criteria=large)
    assert c.verdict == "PASS", (c.failures, c.error)
