"""sub-sil campaign: Parquet rows, resume after SIGKILL, Dask LocalCluster == in-process, refly."""

import math
import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from sub_autopilot.sil.campaign import CampaignSpec, refly, run_campaign, run_inputs


def _rows(path):
    rows = pq.read_table(path).to_pylist()
    for r in rows:
        r.pop("chunk_wall_s")
    return rows


def _same_rows(a, b):
    assert [r["run_id"] for r in a] == [r["run_id"] for r in b]
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            if isinstance(x[k], float) and math.isnan(x[k]):
                assert isinstance(y[k], float) and math.isnan(y[k]), k
            else:
                assert x[k] == y[k], (x["run_id"], k)


SPEC = dict(scenario="step", vehicles=6, speeds_kt=[10.0, 20.0], duration_s=20.0, seed=7, chunk=2, current_kt=1.0)


def test_inputs_are_seeded_and_in_the_rows(tmp_path):
    spec = CampaignSpec(**SPEC)
    assert run_inputs(spec, 3) == run_inputs(spec, 3)
    assert run_inputs(spec, 3)["factors"] != run_inputs(spec, 4)["factors"]
    assert run_inputs(spec, 7)["speed_kt"] == 20.0
    s = run_campaign(spec, tmp_path / "a", workers=0, progress=False)
    rows = _rows(tmp_path / "a" / "runs.parquet")
    assert s["runs"] == 12 == len(rows) and s["scheduler"] == "in-process"
    r = rows[5]
    inp = run_inputs(spec, 5)
    assert r["k_Zw"] == inp["factors"]["Zw"] and r["noise_seed"] == inp["noise_seed"]
    assert (tmp_path / "a" / "report.md").exists() and (tmp_path / "a" / "pass_probability.png").exists()
    # any run flies again through the scalar batch with the same figures
    stored, fresh = refly(tmp_path / "a", 9)
    for k, v in fresh.items():
        if isinstance(v, float) and not math.isnan(v):
            assert v == pytest.approx(stored[k], rel=1e-9, abs=1e-9), k
        else:
            assert (v == stored[k]) or (isinstance(v, float) and math.isnan(stored[k])), k
    # a different campaign in the same directory is refused
    with pytest.raises(ValueError, match="different campaign"):
        run_campaign(CampaignSpec(**{**SPEC, "seed": 8}), tmp_path / "a", workers=0, progress=False)


def test_killed_campaign_resumes_to_the_same_parquet(tmp_path):
    ref = tmp_path / "ref"
    run_campaign(CampaignSpec(**SPEC), ref, workers=0, progress=False)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "sub_autopilot.sil.cli", "campaign", "--vehicles", "6", "--scenario", "step",
           "--speeds", "10,20", "--duration-s", "20", "--seed", "7", "--chunk", "2", "--current-kt", "1",
           "--workers", "0", "--out", str(out)]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ))
    parts = out / "parts"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(list(parts.glob("*.parquet"))) < 1:
        assert p.poll() is None, "the campaign ended before it could be killed"
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=60)
    done = len(list(parts.glob("*.parquet")))
    assert 1 <= done < 6 and not (out / "runs.parquet").exists()
    s = run_campaign(CampaignSpec(**SPEC), out, workers=0, progress=False)
    assert s["chunks_resumed"] == done
    _same_rows(_rows(ref / "runs.parquet"), _rows(out / "runs.parquet"))


def test_two_worker_local_cluster_equals_single_process(tmp_path):
    spec = dict(SPEC, vehicles=4, speeds_kt=[20.0], duration_s=10.0)
    a = run_campaign(CampaignSpec(**spec), tmp_path / "one", workers=0, progress=False)
    b = run_campaign(CampaignSpec(**spec), tmp_path / "two", workers=2, progress=False)
    assert a["scheduler"] == "in-process" and b["scheduler"].startswith("tcp://")
    _same_rows(_rows(tmp_path / "one" / "runs.parquet"), _rows(tmp_path / "two" / "runs.parquet"))


def test_cli_usage_errors_exit_2(tmp_path):
    from sub_autopilot.sil.cli import main

    assert main(["campaign", "--vehicles", "0", "--scenario", "step", "--out", str(tmp_path / "x")]) == 2
    assert main(["campaign", "--vehicles", "2", "--scenario", "nope_no_such", "--out", str(tmp_path / "y")]) == 2
    assert main(["campaign", "--out", str(tmp_path / "z")]) == 2
    assert not (tmp_path / "x" / "runs.parquet").exists()
