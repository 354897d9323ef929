"""`sub-design` command line: reproduce --json keys, schedule from model files, plots."""

import json
import os

import numpy as np
import pytest
import yaml

from sub_sim.thesis_models import thesis_model
from sub_autopilot.design.cli import main
from sub_autopilot.design.pipeline import thesis_designs
from sub_autopilot.design.records import load_record
from sub_autopilot.schedule import GainSchedule


def test_reproduce_json_has_the_documented_keys(capsys):
    assert main(["reproduce", "--json", "--no-grid"]) == 0
    out = json.loads(capsys.readouterr().out)
    for s in ("5", "10", "20"):
        d = out["designs"][s]
        assert np.shape(d["G"]) == (2, 12) and np.shape(d["H"]) == (12, 2)
        assert set(d["margins"]) >= {
            "additive_gm_db",
            "additive_pm_deg",
            "multiplicative_gm_db",
            "multiplicative_pm_deg",
        }
        assert len(d["poles"]) == 12 and len(d["zeros"]) == 6
    assert out["designs"]["20"]["margins"]["multiplicative_gm_db"][0] == "-inf"
    step = out["step_20kt"]
    assert set(step) >= {"heading_settle_s", "depth_settle_s", "max_sternplane_deg", "max_rudder_deg"}
    # Section 4.7.4: 28 s / 54 s / 16.2 deg / 4.5 deg (10 %).
    assert step["heading_settle_s"] == pytest.approx(28.0, rel=0.1)
    assert step["max_rudder_deg"] == pytest.approx(4.5, rel=0.1)


def test_reproduce_text_shows_thesis_and_computed(capsys):
    assert main(["reproduce", "--no-grid"]) == 0
    text = capsys.readouterr().out
    assert "[-4.730, 11.200]" in text and "computed" in text and "Table C.4" in text


def test_schedule_from_model_files(tmp_path, capsys):
    files = []
    for s in (10.0, 20.0):
        p = tmp_path / f"m{s:g}.yaml"
        yaml.safe_dump(thesis_model(s).to_dict(), open(p, "w"))
        files.append(str(p))
    out = tmp_path / "designs"
    sf = tmp_path / "designs" / "sched.yaml"
    assert (
        main(
            [
                "schedule",
                "--from",
                "model",
                "--model",
                *files,
                "--q",
                "100",
                "--out",
                str(out),
                "--prefix",
                "m",
                "--schedule-file",
                str(sf),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out.split()
    assert str(out / "m_20kt.yaml") in printed
    rec = load_record(out / "m_20kt.yaml")
    ref = thesis_designs(analysis=False)[20.0]
    np.testing.assert_allclose(rec.G, ref.G, rtol=1e-8, atol=1e-10)
    sched = GainSchedule.from_records(str(sf))
    assert sched.speeds_kt == (10.0, 20.0)


def test_schedule_from_thesis_rejects_speeds_it_has_no_model_for(tmp_path):
    with pytest.raises(SystemExit, match="7.0"):
        main(["schedule", "--from", "thesis", "--speeds", "7", "--out", str(tmp_path)])


def test_bad_model_file_is_a_clear_error(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("speed_kt: 10\n")
    assert main(["schedule", "--from", "model", "--model", str(p), "--out", str(tmp_path)]) == 2
    assert "bad.yaml" in capsys.readouterr().err


def test_plots_writes_one_png_per_thesis_figure(tmp_path, capsys):
    assert main(["plots", "--out", str(tmp_path), "--no-schedule"]) == 0
    names = sorted(os.listdir(tmp_path))
    for fig in ("2_6", "4_7", "4_8", "4_9", "4_10", "4_11", "4_12", "5_7", "5_8", "5_9", "5_10"):
        f = tmp_path / f"fig_{fig}.png"
        assert f.exists() and f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{f} missing; have {names}"


def test_schedule_figure(tmp_path):
    from sub_autopilot.design.plots import plot_schedule

    sched = GainSchedule(thesis_designs(analysis=False).values())
    p = plot_schedule({"thesis": (sched, None)}, str(tmp_path / "s.png"), step_kt=5.0)
    assert open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
