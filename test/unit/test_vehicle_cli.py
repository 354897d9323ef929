"""`sub-sim` command line: JSON keys and error handling."""

import json

import numpy as np

from sub_sim import cli


def _json(capsys, argv):
    assert cli.main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_linearize_json_has_states_inputs_matrices_and_units(capsys):
    d = _json(capsys, ["linearize", "--speed-kt", "20", "--json"])
    for k in ("states", "inputs", "A", "B", "C", "units"):
        assert k in d, f"missing key {k}: {sorted(d)}"
    assert np.array(d["A"]).shape == (10, 10) and np.array(d["B"]).shape == (10, 3)
    assert d["states"][:3] == ["u", "v", "w"] and d["inputs"] == ["sternplane", "fairwater", "rudder"]


def test_linearize_json_of_thesis_linear_model(capsys):
    d = _json(capsys, ["linearize", "--speed-kt", "10", "--linear", "--json"])
    assert abs(d["A"][9][7] + 16.7) < 1e-9, d["A"][9][7]


def test_maneuver_json_gives_time_heading_depth_and_all_states(capsys):
    d = _json(capsys, ["maneuver", "--speed-kt", "20", "--rudder-deg", "2", "--duration", "30", "--json"])
    for k in ("t", "psi_deg", "z_ft", "u_fps", "v_fps", "r_rad_s", "phi_deg", "x_ft", "y_ft", "rudder_deg"):
        assert k in d, f"missing {k}"
    assert len(d["t"]) == len(d["psi_deg"]) == 301
    assert d["psi_deg"][-1] < -5.0, f"psi(30 s) {d['psi_deg'][-1]} deg for +2 deg rudder"
    assert abs(d["rudder_deg"][0] - 2.0) < 1e-9


def test_trim_json(capsys):
    d = _json(capsys, ["trim", "--speed-kt", "15", "--json"])
    assert abs(d["x"][0] - 25.3171) < 1e-3 and len(d["x"]) == 12


def test_speed_outside_range_is_an_error_exit_naming_range(capsys):
    assert cli.main(["trim", "--speed-kt", "35"]) == 2
    err = capsys.readouterr().err
    assert "35" in err and "[5.0, 30.0]" in err, err


def test_report_prints_all_four_figure_groups(capsys):
    fig = cli.report(out=lambda s: None)
    assert set(fig["speeds"]) == {5.0, 10.0, 20.0}
    assert "rudder_psi_deg" in fig["anchors"] and len(fig["trim"]) == 26
