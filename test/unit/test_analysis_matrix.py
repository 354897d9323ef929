"""The scenario matrix (batch backend, a few short cells)."""

import json

import pytest

from sub_autopilot.sil import matrix


def test_cell_durations_follow_the_thesis_run_lengths_and_table_3_2():
    # 7 kt: the thesis ran 600 s (5.5.1); 15 kt: 400 s (5.5.1); 5 kt: 1.5 x 400 s -> 600 s;
    # 8 kt: 1.5 x 340 s -> 600 s (the shipped 300 s failed the 3 % heading error there).
    got = {sp: matrix.cell_duration_s("step", sp, 300.0) for sp in (5, 7, 8, 15, 20, 30)}
    assert got == {5: 600.0, 7: 600.0, 8: 600.0, 15: 400.0, 20: 300.0, 30: 300.0}, got


def test_perturbed_vehicle_scales_the_20_linear_coefficients_within_20_percent():
    v, f = matrix.perturbed_vehicle(3)
    v2, f2 = matrix.perturbed_vehicle(3)
    assert f == f2 and len(f) == 20 and {"Yv", "Mq", "Ndr", "Zds"} <= set(f)
    assert all(0.8 <= x <= 1.2 for x in f.values()), f
    from sub_sim.vehicle import load_vehicle

    base = load_vehicle()
    assert v.c["Mq"] == pytest.approx(base.c["Mq"] * f["Mq"])
    assert v.c["Xudot"] == base.c["Xudot"], "added mass is not a linear coefficient"


def test_a_cell_too_short_to_settle_fails_the_settle_criterion(tmp_path):
    # 20 kt step for 30 s: the shaped 10 deg reference alone takes 45 s (0.02 deg/s^2).
    c = matrix.run_cell("step", 20.0, backend="batch", duration_s=30.0, out_dir=tmp_path)
    assert c.verdict == "FAIL", (c.verdict, c.error)
    assert any(f.startswith("heading_settle=") for f in c.failures), c.failures
    assert (tmp_path / "cells" / "step_20kt.md").exists()


def test_matrix_outputs_flag_the_backend(tmp_path):
    res, paths = matrix.run_matrix(
        speeds=[20.0],
        scenarios=["dive"],
        speed_ramp=False,
        backend="batch",
        out_dir=tmp_path,
        progress=False,
        extra_cases=(),
    )
    assert [c.verdict for c in res.cells] == ["PASS"], [(c.verdict, c.failures, c.error) for c in res.cells]
    summary = paths["summary"].read_text()
    assert "backend: **batch" in summary
    data = json.loads(paths["json"].read_text())
    assert data["backend"] == "batch" and data["cells"][0]["metrics"]["max_heading_deviation_deg"] < 3.0
    sbs = paths["side_by_side"].read_text()
    assert "| 4.7.5 | 4.15 | 20 | dive |" in sbs
    # The same case with the thesis's own 20 kt design, in its own column.
    assert [(c.scenario, c.speed_kt, c.vehicle) for c in res.thesis_gains] == [("dive", 20.0, "20 kt")]
    assert "ours, thesis gains" in sbs
    row = [r for r in data["side_by_side"] if r["id"] == "20kt_dive" and r["quantity"] == "overshoot"][0]
    assert row["ours_thesis_gains"] is not None and row["ours"] is not None
    assert paths["grid"].read_bytes()[:4] == b"\x89PNG"


def test_unknown_backend_is_an_error_cell(tmp_path):
    c = matrix.run_cell("step", 20.0, backend="nope", duration_s=10.0)
    assert c.verdict == "ERROR" and "backend must be one of" in c.error


def test_rejudge_bags_of_an_earlier_graph_matrix(tmp_path):
    from analysis_bagfactory import first_order_run, write_bag

    d = tmp_path / "bags"
    d.mkdir()
    meta = {"scenario": "step", "speed_kt": 20}
    write_bag(d / "step_20kt_nominal.mcap", *first_order_run(tau_h=30.0, tau_z=40.0), meta=meta)
    write_bag(
        d / "step_30kt_nominal.mcap",
        *first_order_run(tau_h=60.0, tau_z=40.0, speed_kt=30.0),
        meta=dict(meta, speed_kt=30),
    )
    (d / "notes.mcap").write_bytes(b"not a bag")
    res, paths = matrix.rejudge_bags(d, tmp_path / "out", progress=False)
    got = {(c.scenario, c.speed_kt): c.verdict for c in res.cells}
    # 30 kt: tau 60 s settles at 138 s > 100 s (Table 3.2 at 30 kt).
    assert got == {("step", 20.0): "PASS", ("step", 30.0): "FAIL"}, got
    assert "backend: **graph" in paths["summary"].read_text()


def test_rejudge_takes_bag_directories_files_and_globs(tmp_path):
    from analysis_bagfactory import first_order_run, write_bag

    d = tmp_path / "bags"
    d.mkdir()
    meta = {"scenario": "step", "speed_kt": 20}
    # A bag directory as the recorder writes it by default (rewritten by bagio's writer), and a
    # single .mcap file.
    from sub_autopilot import bagio

    write_bag(tmp_path / "one.mcap", *first_order_run(tau_h=30.0, tau_z=40.0), meta=meta)
    bagio.recover(tmp_path / "one.mcap", d / "step_20kt_nominal")
    assert (d / "step_20kt_nominal" / "metadata.yaml").is_file()
    write_bag(
        d / "step_30kt_nominal.mcap",
        *first_order_run(tau_h=60.0, tau_z=40.0, speed_kt=30.0),
        meta=dict(meta, speed_kt=30),
    )
    want = {("step", 20.0): "PASS", ("step", 30.0): "FAIL"}
    for spec in (d, [str(d / "step_*")], [str(d / "step_20kt_nominal"), str(d / "step_30kt_nominal.mcap")]):
        res, _ = matrix.rejudge_bags(spec, tmp_path / "out", progress=False)
        assert {(c.scenario, c.speed_kt): c.verdict for c in res.cells} == want, spec
    assert [p.name for p in matrix.bag_paths(str(d / "step_2*"))] == ["step_20kt_nominal"]
    with pytest.raises(FileNotFoundError, match="no such bag"):
        matrix.bag_paths([str(tmp_path / "nothing_*")])
