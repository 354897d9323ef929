"""Scenario files: the shipped set, units at the YAML edge, and errors that name the file and key."""

import math
from pathlib import Path

import pytest
import yaml

from sub_autopilot.orders import DepthOrder, HeadingOrder, validate_order
from sub_autopilot.sil.scenarios import ScenarioError, list_scenarios, load_scenario, scenario_from_dict

DEG = math.pi / 180.0
REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml"))


def test_the_required_scenarios_are_shipped():
    need = {
        "step",
        "turn",
        "dive",
        "speed_ramp",
        "large_order",
        "stale_measurement",
        "nan_measurement",
        "nan_order",
        "jammed_sternplane",
    }
    assert need <= set(SHIPPED), f"missing {need - set(SHIPPED)}"
    assert set(list_scenarios()) == set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.duration_s > 0 and 5.0 <= sc.speed_kt <= 30.0
    assert sc.description, "each scenario says what it is for"


def test_thesis_scenarios_mean_what_the_thesis_says():
    step = load_scenario("step")
    h, d = step.orders
    assert isinstance(h, HeadingOrder) and h.heading_rad == pytest.approx(10 * DEG) and not h.ramp
    assert isinstance(d, DepthOrder) and d.depth_ft - step.initial_depth_ft == pytest.approx(30.0)
    turn = load_scenario("turn")
    assert turn.orders[0].rate_rad_s == pytest.approx(0.3 * DEG), "30 deg over 100 s"
    dive = load_scenario("dive")
    assert dive.orders[1].rate_ft_s == pytest.approx(0.5), "50 ft over 100 s"
    ramp = load_scenario("speed_ramp")
    assert ramp.speed_command_kt(0) == 5 and ramp.speed_command_kt(300) == pytest.approx(17.5)
    assert ramp.speed_command_kt(1e4) == 30


def test_wrap_scenario_over_s_uses_the_short_way_change():
    sc = scenario_from_dict(
        {
            "duration_s": 100,
            "speed_kt": 20,
            "initial": {"heading_deg": 350},
            "orders": [{"heading_deg": 10, "over_s": 40}],
        },
        name="w",
    )
    assert sc.orders[0].rate_rad_s == pytest.approx(0.5 * DEG), "350 -> 10 is 20 deg, over 40 s"


def test_fault_scenarios_carry_invalid_orders_that_validation_rejects():
    sc = load_scenario("nan_order")
    bad = [f.order for f in sc.faults if f.kind == "order"]
    assert len(bad) == 5
    reasons = [validate_order(o) for o in bad]
    assert all(reasons), reasons


def test_batch_support_is_declared_per_fault():
    assert all(f.batch_supported for f in load_scenario("controller_restart").faults)
    assert not any(f.batch_supported for f in load_scenario("recorder_kill").faults)


BASE = {"duration_s": 100, "speed_kt": 20, "orders": [{"t_s": 0, "depth_ft": 130}]}


@pytest.mark.parametrize(
    "patch, key, words",
    [
        ({"duration_s": None}, "duration_s", "must be a number"),
        ({"speed_kt": 40}, "speed_kt", "[5.0, 30.0]"),
        ({"colour": "red"}, "scenario", "unknown key"),
        ({"orders": [{"t_s": 0, "depth_ft": 130, "rate_ft_s": -0.5}]}, "orders[0].rate_ft_s", "-0.5"),
        ({"orders": [{"t_s": 0, "heading_deg": 10, "rate_ft_s": 1}]}, "orders[0].rate_ft_s", "does not apply"),
        ({"orders": [{"t_s": 0, "depth_ft": 1300}]}, "orders[0].depth_ft", "outside the envelope"),
        ({"orders": [{"t_s": 0, "depth_ft": float("nan")}]}, "orders[0].depth_ft", "finite"),
        ({"orders": [{"t_s": 5, "depth_ft": 130}, {"t_s": 1, "depth_ft": 140}]}, "orders[1].t_s", "time order"),
        ({"orders": [{"t_s": 0, "depth_ft": 130, "heading_deg": 3}]}, "orders[0]", "exactly one"),
        (
            {"faults": [{"t_s": 5, "kind": "jam", "surface": "fairwater", "angle_deg": 25}]},
            "faults[0].angle_deg",
            "[-20.0, 20.0]",
        ),
        ({"faults": [{"t_s": 5, "kind": "nan"}]}, "faults[0].topic", "missing"),
        ({"faults": [{"t_s": 5, "kind": "melt", "topic": "measurement"}]}, "faults[0].kind", "melt"),
        ({"faults": [{"t_s": 5, "kind": "drop", "topic": "/sub/state"}]}, "faults[0].topic", "/sub/state"),
        ({"faults": [{"t_s": 5, "kind": "kill", "node": "controller", "angle_deg": 3}]}, "faults[0]", "do not apply"),
        ({"speed_profile": [{"t_s": 0, "speed_kt": 5}, {"t_s": 0, "speed_kt": 9}]}, "speed_profile[1].t_s", "increase"),
        ({"environment": {"seed": -1}}, "environment.seed", "non-negative"),
    ],
)
def test_malformed_scenarios_name_the_file_and_key(patch, key, words):
    data = dict(BASE)
    for k, v in patch.items():
        if v is None:
            data[k] = "three hundred"
        else:
            data[k] = v
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(data, origin="my.yaml", name="x")
    msg = str(exc.value)
    assert msg.startswith(f"my.yaml: {key}:") and words in msg, msg


def test_yaml_syntax_error_and_missing_file_name_the_file(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("duration_s: [1, 2\n")
    with pytest.raises(ScenarioError, match="broken.yaml: not valid YAML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="no such scenario file.*shipped: .*step"):
        load_scenario("no_such_scenario")


def test_round_trip_of_a_written_file(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump({"duration_s": 50, "speed_kt": 10, "orders": [{"t_s": 1, "heading_deg": -20}]}))
    sc = load_scenario(p)
    assert sc.name == "mine" and sc.orders[0].heading_rad == pytest.approx(-20 * DEG) and sc.orders[0].t == 1
