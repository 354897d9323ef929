"""Bag replay: the controller core re-run on a recorded lockstep run reproduces its commands."""

import math

import numpy as np
import pytest

from analysis_bagfactory import REPO, write_bag
from sub_autopilot.analysis.bag import read_bag
from sub_autopilot.analysis.cli import main
from sub_autopilot.analysis.replay import ReplayError, replay_run


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory):
    """A 40 s batch (lockstep) run written to a bag: steps, then a ramp turn at 20 s."""
    from sub_autopilot.schedule import GainSchedule
    from sub_autopilot.sil.batch import run
    from sub_autopilot.sil.scenarios import scenario_from_dict

    sched_path = REPO / "config" / "designs" / "default_schedule.yaml"
    sc = scenario_from_dict(
        {
            "duration_s": 40,
            "speed_kt": 20,
            "initial": {"heading_deg": 0.0, "depth_ft": 100.0},
            "orders": [
                {"t_s": 0, "heading_deg": 10.0},
                {"t_s": 0, "depth_ft": 130.0},
                {"t_s": 20, "heading_deg": 20.0, "over_s": 20},
            ],
        },
        name="replay_test",
    )
    r = run(sc, schedule=GainSchedule.from_records(sched_path))
    orders = [dict(t=o.t, kind=o.kind, value=o.value, ramp=o.ramp, rate=o.rate) for o in r.orders]
    meta = {
        "scenario": "replay_test",
        "speed_kt": 20,
        "parameters": {
            "controller": {
                "period_s": 0.1,
                "estimator_input": "actual",
                "schedule": str(sched_path),
                "order_mode": "shaped",
                "error_limit_speed_kt": 15.0,
            }
        },
    }
    d = tmp_path_factory.mktemp("replay")
    refs = np.column_stack([r.heading_reference, r.depth_reference])
    good = write_bag(
        d / "lockstep.mcap",
        r.t,
        r.heading,
        r.depth,
        r.speed,
        r.surfaces,
        orders,
        commands=r.commands,
        references=refs,
        meta=meta,
    )
    off = r.commands.copy()
    off[r.t >= 10.0, 2] += math.radians(0.5)  # a "regression": rudder 0.5 deg off from 10 s
    bad = write_bag(
        d / "regressed.mcap",
        r.t,
        r.heading,
        r.depth,
        r.speed,
        r.surfaces,
        orders,
        commands=off,
        references=refs,
        meta=meta,
    )
    nocmd = write_bag(d / "nocmd.mcap", r.t, r.heading, r.depth, r.speed, r.surfaces, orders, meta=meta)
    return r, good, bad, nocmd


def test_replay_of_a_lockstep_bag_reproduces_the_commands(lockstep):
    _, good, _, _ = lockstep
    res = replay_run(read_bag(good))
    assert res.t.size == 401
    assert res.max_diff_deg < 1e-9, f"largest difference {res.max_diff_deg} deg at {res.t_max_diff_s} s"
    assert res.parameters["period_s"] == 0.1 and res.parameters["estimator_input"] == "actual"
    assert res.parameters["schedule"].endswith("default_schedule.yaml")
    assert res.parameters["order_mode"] == "shaped"
    assert "error_limits" not in res.parameters  # the thesis's clip applies in the thesis mode


def test_replay_of_a_first_release_bag_uses_its_gains_and_the_thesis_order_mode(tmp_path):
    # Bags of the first release recorded schedule_files ([""]: its plant designs, now
    # config/designs/plant_noint) and flew the thesis order handling with the error limits.
    from sub_autopilot.schedule import load_schedule
    from sub_autopilot.sil.batch import run
    from sub_autopilot.sil.scenarios import scenario_from_dict

    sc = scenario_from_dict(
        {
            "duration_s": 30,
            "speed_kt": 20,
            "initial": {"heading_deg": 0.0, "depth_ft": 100.0},
            "orders": [{"t_s": 0, "heading_deg": 10.0}, {"t_s": 0, "depth_ft": 130.0}],
        },
        name="legacy",
    )
    r = run(sc, schedule=load_schedule("plant-noint"), order_mode="thesis")
    orders = [dict(t=o.t, kind=o.kind, value=o.value, ramp=o.ramp, rate=o.rate) for o in r.orders]
    meta = {"parameters": {"controller": {"period_s": 0.1, "schedule_files": [""], "error_limit_speed_kt": 15.0}}}
    refs = np.column_stack([r.heading_reference, r.depth_reference])
    bag = write_bag(
        tmp_path / "legacy.mcap",
        r.t,
        r.heading,
        r.depth,
        r.speed,
        r.surfaces,
        orders,
        commands=r.commands,
        references=refs,
        meta=meta,
    )
    res = replay_run(read_bag(bag))
    assert res.parameters["schedule"] == "plant-noint" and res.parameters["order_mode"] == "thesis"
    assert res.max_diff_deg < 1e-9, res.max_diff_deg


def test_replay_with_other_gains_shows_the_difference(lockstep):
    from sub_autopilot.design.records import load_record
    from sub_autopilot.schedule import GainSchedule

    r, _, _, _ = lockstep
    only20 = GainSchedule([load_record(REPO / "config" / "designs" / "thesis_20kt.yaml")])
    r.meta["parameters"] = {"schedule": str(REPO / "config" / "designs" / "default_schedule.yaml")}
    res = replay_run(r, schedule=only20)
    assert res.max_diff_deg > 1.0, f"thesis 20 kt gains alone vs the default schedule: {res.max_diff_deg} deg"


def test_replay_cli_exit_codes(lockstep, capsys):
    _, good, bad, nocmd = lockstep
    assert main(["replay", str(good)]) == 0
    assert "largest command difference" in capsys.readouterr().out
    assert main(["replay", str(bad), "--json"]) == 5
    out = capsys.readouterr().out
    assert '"within_tolerance": false' in out
    assert main(["replay", str(nocmd)]) == 6
    assert "no recorded commands" in capsys.readouterr().err


def test_replay_needs_commands():
    from sub_autopilot.analysis.run import Run

    r = Run(t=np.arange(3.0), heading=np.zeros(3), depth=np.zeros(3), speed=np.ones(3), surfaces=np.zeros((3, 3)))
    with pytest.raises(ReplayError, match="no recorded commands"):
        replay_run(r)


def test_replay_cli_with_other_gains_reports_the_difference(lockstep, capsys):
    _, good, _, _ = lockstep
    rec20 = str(REPO / "config" / "designs" / "thesis_20kt.yaml")
    assert main(["replay", str(good), "--schedule", rec20, "--json"]) == 5
    out = capsys.readouterr().out
    import json

    d = json.loads(out[out.index("{") :])
    assert d["max_diff_deg"] > 1.0 and d["parameters"]["schedule"] == "given", d


def _convert(src, dst, storage):
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("rosbags-convert")
    out = subprocess.run(
        [str(exe), "--src", str(src), "--dst", str(dst), "--dst-storage", storage],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return dst


def test_run_description_survives_rosbags_convert_to_sqlite3_and_back(lockstep, tmp_path, capsys):
    """The writer puts the run description on /sub/run_info too, so rosbags-convert (which
    drops MCAP metadata records) keeps it: analysis and replay work on every stage."""
    from sub_autopilot import bagio

    _, good, _, _ = lockstep
    ours = tmp_path / "lockstep"  # a bag directory written by BagWriter
    bagio.recover(good, ours)
    db3 = _convert(ours, tmp_path / "lockstep_db3", "sqlite3")
    back = _convert(db3, tmp_path / "lockstep_back", "mcap")
    for bag in (ours, db3, back):
        run = read_bag(bag)
        assert run.meta["scenario"] == "replay_test" and run.meta["speed_kt"] == 20.0, bag
        assert run.meta["parameters"]["controller"]["estimator_input"] == "actual"
        assert "/sub/run_info" not in run.meta["ignored_topics"]
        assert main(["replay", str(bag)]) == 0, capsys.readouterr().err
        # A 40 s run does not settle: a verdict (0 or 1), not a bag error, naming the scenario.
        assert main([str(bag), "--no-plot", "--out", str(tmp_path / f"rep_{bag.name}")]) in (0, 1)
        assert "replay_test" in capsys.readouterr().out
    assert "/sub/run_info" in bagio.scan(db3).counts


def test_replay_refuses_a_bag_without_run_description_unless_given_the_parameters(lockstep, tmp_path, capsys):
    import yaml

    _, good, _, _ = lockstep
    # The test factory writes only the MCAP metadata record, which the conversion drops.
    db3 = _convert(good, tmp_path / "bare_db3", "sqlite3")
    assert "scenario" not in read_bag(db3).meta
    assert main(["replay", str(db3)]) == 6
    err = capsys.readouterr().err
    assert "no run description" in err and "--params FILE" in err and "Traceback" not in err
    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump(
            {
                "controller": {
                    "ros__parameters": {
                        "period_s": 0.1,
                        "estimator_input": "actual",
                        "error_limit_speed_kt": 15.0,
                        "schedule": str(REPO / "config" / "designs" / "default_schedule.yaml"),
                        "order_mode": "shaped",
                    }
                }
            }
        )
    )
    assert main(["replay", str(db3), "--params", str(params)]) == 0
    assert "largest command difference" in capsys.readouterr().out
    assert main(["replay", str(db3), "--params", str(tmp_path / "nope.yaml")]) == 2
