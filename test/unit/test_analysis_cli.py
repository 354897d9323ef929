"""``sub-analyze``: verdicts, exit codes, report files."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from analysis_bagfactory import first_order_run, write_bag
from sub_autopilot.analysis.cli import main

REPO = Path(__file__).resolve().parents[2]
META = {"scenario": "step", "speed_kt": 20, "parameters": {}, "git_revision": "abc"}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    # Passes the thesis specs at 20 kt: settles in 69 s / 92 s < 200 s (Table 3.2), errors at
    # 200 s 0.13 % / 0.67 % < 3 % (section 3.3).
    good = write_bag(d / "good.mcap", *first_order_run(tau_h=30.0, tau_z=40.0), meta=META)
    # Fails: heading tau 100 s settles at 230 s > 200 s.
    slow = write_bag(d / "slow.mcap", *first_order_run(tau_h=100.0, tau_z=40.0, t_end=400.0), meta=META)
    return d, good, slow


def test_passing_run_exits_0_and_writes_md_json_png(bags, capsys):
    d, good, _ = bags
    out = d / "rep_good"
    assert main([str(good), "--out", str(out)]) == 0
    for ext in ("md", "json", "png"):
        assert (out / f"good.{ext}").stat().st_size > 0, ext
    rep = json.loads((out / "good.json").read_text())
    assert rep["verdict"] == "PASS"
    assert rep["metrics"]["heading_settle_s"] == pytest.approx(30 * math.log(10), abs=0.02)
    assert "verdict: PASS" in capsys.readouterr().out
    png = (out / "good.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_failing_criterion_exits_1_and_names_it(bags, capsys):
    d, _, slow = bags
    assert main([str(slow), "--out", str(d / "rep_slow"), "--json", "--no-plot"]) == 1
    rep = json.loads(capsys.readouterr().out)
    failed = {c["id"] for c in rep["criteria"] if c["status"] == "fail"}
    assert "heading_settle" in failed, failed
    (hs,) = [c for c in rep["criteria"] if c["id"] == "heading_settle"]
    assert hs["value"] == pytest.approx(100 * math.log(10), abs=0.05) and hs["limit"] == "<= 200"


def test_custom_criteria_file_changes_the_verdict(bags, tmp_path):
    _, _, slow = bags
    c = tmp_path / "lenient.yaml"
    c.write_text(
        "format: sub_autopilot.criteria/1\nname: lenient\ncriteria:\n"
        "  - {id: hs, order: {kind: heading, shape: step}, metric: settle_s, max: 250,"
        " if_missing: fail}\n"
    )
    assert main([str(slow), "--criteria", str(c), "--out", str(tmp_path / "r"), "--no-plot"]) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("criteria: []\n")
    assert main([str(slow), "--criteria", str(bad), "--out", str(tmp_path / "r2")]) == 2


def test_unreadable_and_incomplete_bags_have_distinct_exit_codes(bags, tmp_path, capsys):
    _, good, _ = bags
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"garbage" * 10)
    assert main([str(junk), "--out", str(tmp_path / "a")]) == 3
    assert "not an MCAP file" in capsys.readouterr().err
    # A real rosbag2 file without our topics (test/data/rosbag2/PROVENANCE.md).
    sample = Path(__file__).resolve().parents[1] / "data" / "rosbag2" / "only_topics.mcap"
    assert main([str(sample), "--out", str(tmp_path / "b")]) == 4
    assert "missing topics: /sub/state" in capsys.readouterr().err
    cut = tmp_path / "killed.mcap"
    data = good.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.8)])
    # Truncated at 80 %: analysed, with a warning on stderr; the verdict is INCOMPLETE (its own
    # exit code) unless a criterion failed, or judged on what it holds when the user allows it.
    code = main([str(cut), "--out", str(tmp_path / "c"), "--no-plot"])
    err = capsys.readouterr().err
    assert "truncated" in err and code in (1, 7), (code, err)
    assert main([str(cut), "--out", str(tmp_path / "d"), "--no-plot", "--allow-incomplete"]) in (0, 1)


def test_module_entry_point_runs_as_a_process(bags, tmp_path):
    _, good, _ = bags
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "sub_autopilot.analysis.cli",
            str(good),
            "--json",
            "--no-plot",
            "--out",
            str(tmp_path / "p"),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["metrics"]["max_sternplane_deg"] == pytest.approx(5.0)


def test_every_bag_layout_and_storage_gives_the_same_report(bags, tmp_path, capsys):
    """sub-analyze takes the .mcap file, a bag directory and a sqlite3 (db3) bag, directory or
    file; the directories are made by rosbags-convert, an independent rosbag2 writer."""
    _, good, _ = bags
    exe = Path(sys.executable).with_name("rosbags-convert")
    mcap_dir, db3_dir = tmp_path / "good_dir", tmp_path / "good_db3"
    for dst, storage in ((mcap_dir, "mcap"), (db3_dir, "sqlite3")):
        out = subprocess.run(
            [str(exe), "--src", str(good), "--dst", str(dst), "--dst-storage", storage],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 0, out.stderr
    db3_file = next(db3_dir.glob("*.db3"))
    reports = {}
    for bag in (good, mcap_dir, db3_dir, db3_file):
        assert main([str(bag), "--json", "--no-plot", "--out", str(tmp_path / f"rep_{bag.name}")]) == 0
        rep = json.loads(capsys.readouterr().out)
        reports[bag.name] = rep["metrics"]["heading_settle_s"], rep["metrics"]["depth_settle_s"]
    assert len(set(reports.values())) == 1, reports
    assert reports[good.name][0] == pytest.approx(30 * math.log(10), abs=0.02)


@pytest.mark.parametrize("sample", ["sqlite3_talker", "sqlite3_cdr_test", "mcap_cdr_test"])
def test_real_rosbag2_directories_name_the_missing_topics(sample, capsys):
    bag = Path(__file__).resolve().parents[1] / "data" / "rosbag2" / sample
    assert main([str(bag), "--no-plot", "--out", "/nonexistent/never-written"]) == 4
    err = capsys.readouterr().err
    assert "missing topics: /sub/state" in err and "Traceback" not in err
