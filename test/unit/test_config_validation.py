"""Configuration files fail safe (issue 11, item 6): one line, exit 2, never a traceback.

* vehicle files (``sub_sim.vehicle``): missing, malformed, incomplete, source data sets,
  non-finite or absurd coefficients (bounds in ``config/vehicle/bounds.yaml``, derived from the
  shipped data sets by ``vehicle_bounds_rule.py``; +-20 % perturbations pass);
* design records (``sub_autopilot.design.records``): speed outside 5-30 kt or not that of the
  model the record stores;
* schedules (``sub_autopilot.schedule``): a missing record;
* parameter files (``sub_autopilot.nodes.config``): missing, malformed, unknown names, wrong types;
* the real CLIs and node executables, as subprocesses: exit 2, one line, no "Traceback".
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sub_autopilot.design.records import load_record, load_schedule_paths
from sub_autopilot.errors import ConfigError
from sub_autopilot.nodes.config import (
    CONFIGS,
    check_params_file,
    params_file_entries,
    split_params_files,
)
from sub_autopilot.schedule import load_schedule
from sub_sim.vehicle import (
    REQUIRED,
    MissingCoefficients,
    VehicleError,
    check_vehicle,
    load_bounds,
    load_vehicle,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from vehicle_bounds_rule import derive_bounds  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
VEH = REPO / "config" / "vehicle"
DESIGNS = REPO / "config" / "designs"
PARAMS = REPO / "config" / "params"
BIN = Path(sys.executable).parent
EXE_DIR = REPO / "install" / "sub_autopilot" / "lib" / "sub_autopilot"
#: Constants of the environment, not of the vehicle: not perturbed (their bounds are physical).
CONSTANTS = ("rho_slug_ft3", "g_fps2")


def _thesis_doc():
    return yaml.safe_load((VEH / "thesis_vehicle.yaml").read_text(encoding="utf-8"))


def _write(path, doc):
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


# --------------------------------------------------------------------------- vehicle
def test_the_bounds_file_is_what_its_stated_rule_gives_from_the_shipped_data_sets():
    shipped = yaml.safe_load((VEH / "bounds.yaml").read_text(encoding="utf-8"))
    derived = derive_bounds()
    assert shipped["coefficients"] == derived["coefficients"]
    assert shipped["stations"] == derived["stations"]
    assert set(shipped["coefficients"]) == set(REQUIRED)


@pytest.mark.parametrize("name", ["thesis_vehicle.yaml", "thesis_vehicle_vortex.yaml"])
def test_plus_minus_20_percent_perturbations_of_the_shipped_vehicle_pass(name):
    v = load_vehicle(VEH / name)
    names = [k for k in REQUIRED if k not in CONSTANTS]
    rng = np.random.default_rng(20261221)
    for _ in range(300):
        f = rng.uniform(0.8, 1.2, size=len(names))
        check_vehicle(v.with_coefficients(**{k: v.c[k] * x for k, x in zip(names, f)}))
    for corner in (0.8, 1.2):
        check_vehicle(v.with_coefficients(**{k: v.c[k] * corner for k in names}))


@pytest.mark.parametrize(
    "edit,words",
    [
        (lambda d: d["linear"]["Mw"].update(value=1e308), ["Mw", "1e+308", "outside"]),
        (lambda d: d["linear"]["Zw"].update(value=-1000 * d["linear"]["Zw"]["value"]), ["Zw", "outside"]),
        (lambda d: d["linear"]["Nr"].update(value=-d["linear"]["Nr"]["value"]), ["Nr", "outside [-0.16, 0]"]),
        (lambda d: d["mass"]["m"].update(value=0.0), ["m = 0", "outside"]),
        (lambda d: d["constants"]["rho_slug_ft3"].update(value=1000.0), ["rho_slug_ft3", "outside"]),
        (lambda d: d["linear"]["Yv"].update(value=float("nan")), ["Yv", "not finite"]),
        (lambda d: d["linear"]["Yv"].update(value="big"), ["linear.Yv", "must be a number", "big"]),
        (lambda d: d["stations"]["D_over_L"].__setitem__(0, 5.0), ["stations.D_over_L", "outside"]),
        (lambda d: d["linear"].update(Yvv={"value": 0.1, "source": "typo"}), ["unknown coefficient", "Yvv"]),
        (lambda d: d.update(linaer={}), ["unknown section", "linaer"]),
        (lambda d: (d["linear"].pop("Nr"), d["mass"].pop("Iy")), ["lacks 2 coefficient", "Iy, Nr"]),
        (lambda d: d["stations"].pop("dx_over_L"), ["stations.dx_over_L"]),
    ],
)
def test_a_bad_vehicle_file_is_one_line_naming_the_key(tmp_path, edit, words):
    doc = _thesis_doc()
    edit(doc)
    p = _write(tmp_path / "bad_vehicle.yaml", doc)
    with pytest.raises(VehicleError) as exc:
        load_vehicle(p)
    msg = str(exc.value)
    assert "\n" not in msg and "bad_vehicle.yaml" in msg, msg
    for w in words:
        assert w in msg, msg


def test_missing_coefficients_are_also_a_key_error_with_a_plain_message(tmp_path):
    doc = _thesis_doc()
    del doc["linear"]["Nr"]
    with pytest.raises(KeyError) as exc:
        load_vehicle(_write(tmp_path / "v.yaml", doc))
    assert isinstance(exc.value, MissingCoefficients) and not str(exc.value).startswith("'")


@pytest.mark.parametrize("name", ["suboff_roddy_1990.yaml", "npsauv_healey_lienard_1993.yaml", "bounds.yaml"])
def test_the_shipped_source_data_sets_say_they_are_not_flyable(name):
    doc = yaml.safe_load((VEH / name).read_text(encoding="utf-8"))
    assert doc["flyable"] is False and len(doc["flyable_reason"]) > 20
    with pytest.raises(VehicleError, match="is a source data set, not a flyable vehicle: ") as exc:
        load_vehicle(VEH / name)
    assert name in str(exc.value) and "\n" not in str(exc.value)


def test_every_flyable_shipped_vehicle_loads():
    flyable = [p for p in VEH.glob("*.yaml") if yaml.safe_load(p.read_text(encoding="utf-8")).get("flyable", True)]
    assert sorted(p.name for p in flyable) == ["thesis_vehicle.yaml", "thesis_vehicle_vortex.yaml"]
    for p in flyable:
        load_vehicle(p)


@pytest.mark.parametrize(
    "text,words",
    [
        (None, ["no such file"]),
        ("name: x\nconstants: {rho_slug_ft3: [1\n", ["not valid YAML", "line 3"]),
        ("- 1\n- 2\n", ["expected a mapping"]),
        ("linear: 5\n", ["section 'linear' must be a mapping"]),
    ],
)
def test_an_unreadable_vehicle_file_is_one_line(tmp_path, text, words):
    p = tmp_path / "v.yaml"
    if text is not None:
        p.write_text(text, encoding="utf-8")
    with pytest.raises(VehicleError) as exc:
        load_vehicle(p)
    assert "\n" not in str(exc.value) and all(w in str(exc.value) for w in words), str(exc.value)


def test_a_mass_matrix_that_is_not_positive_definite_is_refused():
    v = load_vehicle()
    wide = load_bounds()
    wide = {part: {k: (-np.inf, np.inf, "") for k in table} for part, table in wide.items()}
    bad = v.with_coefficients(Mqdot=0.0)  # within the shipped bounds; then Iy < 0:
    bad.c["Iy"] = -0.01
    with pytest.raises(VehicleError, match="not positive definite"):
        check_vehicle(bad, bounds=wide)


def test_with_coefficients_checks_the_bounds_of_what_it_changes():
    v = load_vehicle()
    with pytest.raises(VehicleError, match="Mq = 1e\\+06"):
        v.with_coefficients(Mq=1e6)


# --------------------------------------------------------------------------- design records
def _record(tmp_path, name, edit, src="thesis_20kt.yaml"):
    doc = yaml.safe_load((DESIGNS / src).read_text(encoding="utf-8"))
    edit(doc)
    return _write(tmp_path / name, doc)


@pytest.mark.parametrize(
    "src,edit,words",
    [
        ("thesis_20kt.yaml", lambda d: d.update(speed_kt=100), ["speed_kt must be in [5, 30] kt", "100"]),
        ("thesis_20kt.yaml", lambda d: d.update(speed_kt=2.0), ["speed_kt must be in [5, 30] kt"]),
        ("thesis_20kt.yaml", lambda d: d.update(speed_kt=10.0), ["speed_kt 10 does not match its model", "19.7 kt"]),
        ("plant_07p5kt.yaml", lambda d: d.update(speed_kt=8.0), ["speed_kt 8 does not match its model", "7.5 kt"]),
        ("plant_20kt.yaml", lambda d: d["trim"]["x0"].__setitem__(0, 16.878), ["trim.x0[0]", "16.878"]),
    ],
)
def test_a_record_whose_speed_is_out_of_range_or_not_its_models_is_refused(tmp_path, src, edit, words):
    p = _record(tmp_path, "relabelled.yaml", edit, src)
    with pytest.raises(ConfigError) as exc:
        load_record(p)
    msg = str(exc.value)
    assert "relabelled.yaml" in msg and "\n" not in msg and all(w in msg for w in words), msg


def test_every_shipped_record_matches_its_label():
    paths = [p for p in DESIGNS.rglob("*.yaml") if "records" not in yaml.safe_load(p.read_text(encoding="utf-8"))]
    assert len(paths) >= 29
    for p in paths:
        load_record(p)


def test_a_schedule_naming_a_missing_record_is_one_line_naming_it(tmp_path):
    shutil.copy(DESIGNS / "thesis_05kt.yaml", tmp_path)
    s = tmp_path / "s.yaml"
    s.write_text("records: [thesis_05kt.yaml, nosuch_10kt.yaml]\n", encoding="utf-8")
    for call in (load_schedule_paths, load_schedule):
        with pytest.raises(ConfigError, match=r"record\(s\) \['nosuch_10kt.yaml'\] not found") as exc:
            call(str(s))
        assert "\n" not in str(exc.value)
    s.write_text("records: [thesis_05kt.yaml\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_schedule(str(s))


# --------------------------------------------------------------------------- parameter files
@pytest.mark.parametrize("node", sorted(CONFIGS))
def test_the_shipped_parameter_files_pass_the_check(node):
    assert check_params_file(PARAMS / f"{node}.yaml", node)


@pytest.mark.parametrize(
    "text,words",
    [
        (None, ["no such file"]),
        ("controller:\n  ros__parameters:\n    period_s: [0.1\n", ["not valid YAML", "line 4"]),
        ("controller: {period_s: 0.1}\n", ["'controller/period_s' holds 0.1"]),
        ("controller: {ros__parameters: 5}\n", ["ros__parameters must be a mapping"]),
        ("controller: {ros__parameters: {travel_rad: [0.1, 1]}}\n", ["list of one scalar type"]),
        ("- 1\n", ["got a list"]),
    ],
)
def test_an_unparseable_parameter_file_is_one_line(tmp_path, text, words):
    p = tmp_path / "p.yaml"
    if text is not None:
        p.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        params_file_entries(p)
    assert "\n" not in str(exc.value) and all(w in str(exc.value) for w in words), str(exc.value)


@pytest.mark.parametrize(
    "params,words",
    [
        ({"max_dept_m": 100.0}, ["unknown parameter(s) ['max_dept_m']"]),
        ({"period_s": "fast"}, ["period_s must be a double", "'fast'"]),
        ({"safe_state": "banana"}, ["safe_state must be one of"]),
        ({"autostart": "yes"}, ["autostart must be a bool"]),
    ],
)
def test_check_params_file_names_an_unknown_parameter_or_a_wrong_type(tmp_path, params, words):
    p = _write(tmp_path / "p.yaml", {"controller": {"ros__parameters": params}})
    with pytest.raises(ConfigError) as exc:
        check_params_file(p, "controller")
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_split_params_files_drops_only_the_unreadable_ones(tmp_path):
    good = str(PARAMS / "controller.yaml")
    bad = str(tmp_path / "nosuch.yaml")
    argv = ["exe", "--ros-args", "--params-file", good, "--params-file", bad, "-p", "autostart:=true"]
    out, errors = split_params_files(argv, "controller")
    assert out == ["exe", "--ros-args", "--params-file", good, "-p", "autostart:=true"]
    assert len(errors) == 1 and "nosuch.yaml: no such file" in errors[0]
    assert split_params_files(["exe", "--params-file", bad], "controller") == (["exe", "--params-file", bad], [])


# --------------------------------------------------------------------------- the real CLIs
@pytest.fixture(scope="module")
def bad_dir(tmp_path_factory):
    """Bad inputs of every kind, and config/ trees with one bad parameter file each."""
    d = tmp_path_factory.mktemp("bad")
    (d / "malformed.yaml").write_text("controller:\n  ros__parameters:\n    period_s: [0.1\n", encoding="utf-8")
    _write(d / "typo.yaml", {"controller": {"ros__parameters": {"max_dept_m": 100.0}}})
    _write(d / "wrongtype.yaml", {"controller": {"ros__parameters": {"measurement_timeout_s": "fast"}}})
    for f in ("thesis_05kt.yaml", "thesis_10kt.yaml"):
        shutil.copy(DESIGNS / f, d)
    (d / "sched_missing.yaml").write_text("records: [thesis_05kt.yaml, nosuch_10kt.yaml]\n", encoding="utf-8")
    _record(d, "rec100.yaml", lambda x: x.update(speed_kt=100))
    _record(d, "relabelled10.yaml", lambda x: x.update(speed_kt=10.0))
    (d / "veh_broken.yaml").write_text("name: x\nconstants: {rho_slug_ft3: [1\n", encoding="utf-8")
    doc = _thesis_doc()
    doc["linear"]["Mw"]["value"] = 1e308
    _write(d / "veh_1e308.yaml", doc)
    doc = _thesis_doc()
    del doc["linear"]["Nr"]
    _write(d / "veh_incomplete.yaml", doc)
    for case in ("malformed", "typo", "wrongtype", "missing"):
        tree = d / f"cfg_{case}"
        shutil.copytree(REPO / "config", tree)
        target = tree / "params" / "controller.yaml"
        if case == "missing":
            target.unlink()
        elif case == "malformed":
            shutil.copy(d / "malformed.yaml", target)
        else:
            data = yaml.safe_load(target.read_text(encoding="utf-8"))
            data["controller"]["ros__parameters"].update(
                yaml.safe_load((d / f"{case}.yaml").read_text())["controller"]["ros__parameters"]
            )
            _write(target, data)
    return d


def _cli(args, cwd, env=None, timeout=300):
    out = subprocess.run(
        args, cwd=cwd, env=dict(os.environ, **(env or {})), capture_output=True, text=True, timeout=timeout
    )
    return out.returncode, [ln for ln in out.stderr.splitlines() if ln.strip()], out.stderr


CLI_CASES = [
    ("sub-sim", ["trim", "--speed-kt", "10", "--vehicle", str(VEH / "suboff_roddy_1990.yaml")], {}, "source data set"),
    ("sub-sim", ["trim", "--speed-kt", "10", "--vehicle", "veh_broken.yaml"], {}, "not valid YAML"),
    ("sub-sim", ["trim", "--speed-kt", "10", "--vehicle", "veh_1e308.yaml"], {}, "Mw = 1e+308"),
    ("sub-sim", ["linearize", "--speed-kt", "10", "--vehicle", "veh_incomplete.yaml"], {}, "lacks 1 coefficient"),
    ("sub-sim", ["report", "--vehicle", "nosuch.yaml"], {}, "no such file"),
    ("sub-design", ["verify", "--records", "relabelled10.yaml", "--speeds", "10"], {}, "does not match its model"),
    ("sub-sil", ["matrix", "--backend", "batch", "--schedule", "sched_missing.yaml"], {}, "nosuch_10kt.yaml"),
    ("sub-analyze", ["replay", "BAG", "--params", "malformed.yaml"], {}, "not valid YAML"),
    ("sub-analyze", ["replay", "BAG", "--params", "typo.yaml"], {}, "max_dept_m"),
    ("sub-analyze", ["replay", "BAG", "--set", "period_s=fast"], {}, "period_s must be a double"),
    ("sub-analyze", ["replay", "BAG", "--schedule", "relabelled10.yaml"], {}, "does not match its model"),
]
RUNNER_CASES = [
    ("malformed", "not valid YAML"),
    ("missing", "no such file"),
    ("typo", "max_dept_m"),
    ("wrongtype", "measurement_timeout_s must be a double"),
]


@pytest.fixture(scope="module")
def bag(bad_dir):
    """A 10 s batch run written as a bag (what ``sub-analyze replay`` reads before its options)."""
    from analysis_bagfactory import write_bag

    from sub_autopilot.sil.batch import run
    from sub_autopilot.sil.scenarios import scenario_from_dict

    sc = scenario_from_dict(
        {
            "duration_s": 10,
            "speed_kt": 20,
            "initial": {"heading_deg": 0.0, "depth_ft": 100.0},
            "orders": [{"t_s": 0, "heading_deg": 10.0}, {"t_s": 0, "depth_ft": 110.0}],
        },
        name="config_test",
    )
    r = run(sc, schedule=load_schedule("thesis"))
    orders = [dict(t=o.t, kind=o.kind, value=o.value, ramp=o.ramp, rate=o.rate) for o in r.orders]
    meta = {"scenario": "config_test", "speed_kt": 20, "parameters": {"controller": {"schedule": "thesis"}}}
    return write_bag(
        bad_dir / "run.mcap", r.t, r.heading, r.depth, r.speed, r.surfaces, orders, commands=r.commands, meta=meta
    )


def _assert_one_line(rc, lines, err, word):
    assert rc == 2, err
    assert "Traceback" not in err, err
    assert len(lines) == 1 and word in lines[0], err


@pytest.mark.parametrize("exe,args,env,word", CLI_CASES, ids=[f"{c[0]} {c[1][0]} {c[3]}" for c in CLI_CASES])
def test_the_clis_refuse_a_bad_file_with_one_line_and_exit_2(bad_dir, bag, exe, args, env, word):
    args = [str(bag) if a == "BAG" else a for a in args]
    _assert_one_line(*_cli([str(BIN / exe), *args], bad_dir, env), word)


@pytest.mark.parametrize("case,word", RUNNER_CASES)
def test_the_runner_refuses_a_bad_parameter_file_before_starting_a_node(bad_dir, case, word):
    pytest.importorskip("rclpy", reason="sub-sil run needs ROS 2")
    args = [str(BIN / "sub-sil"), "run", "--scenario", "step", "--speed-kt", "10", "--quiet"]
    rc, lines, err = _cli(
        args + ["--bag-dir", str(bad_dir / "bags")], bad_dir, {"SUB_CONFIG_DIR": str(bad_dir / f"cfg_{case}")}
    )
    _assert_one_line(rc, lines, err, word)
    assert "controller.yaml" in lines[0]


# --------------------------------------------------------------------------- node executables
NODE_CASES = [
    ("controller_node", ["--params-file", "malformed.yaml"], {}, "not valid YAML"),
    ("controller_node", ["--params-file", "nosuch.yaml"], {}, "nosuch.yaml: no such file"),
    ("controller_node", ["--params-file", "wrongtype.yaml"], {}, "measurement_timeout_s must be a double"),
    ("controller_node", ["-p", "schedule:=SCHED"], {}, "nosuch_10kt.yaml"),
    ("controller_node", ["-p", "schedule:=RELABELLED"], {}, "does not match its model"),
    ("plant_node", [], {"SUB_CONFIG_DIR": "VEHTREE"}, "Mw = 1e+308"),
]


@pytest.mark.parametrize("exe,args,env,word", NODE_CASES, ids=[f"{c[0]} {c[3]}" for c in NODE_CASES])
def test_a_node_refuses_a_bad_file_in_configure_with_one_error_line(ros_env, bad_dir, exe, args, env, word):
    if not (EXE_DIR / exe).is_file():
        pytest.skip(f"{EXE_DIR / exe} missing: run scripts/setup.sh")
    tree = bad_dir / "cfg_vehicle"
    if not tree.exists():
        shutil.copytree(REPO / "config", tree)
        shutil.copy(bad_dir / "veh_1e308.yaml", tree / "vehicle" / "thesis_vehicle.yaml")
    subst = {
        "SCHED": str(bad_dir / "sched_missing.yaml"),
        "REC100": str(bad_dir / "rec100.yaml"),
        "RELABELLED": str(bad_dir / "relabelled10.yaml"),
        "VEHTREE": str(tree),
    }

    def sub(a):
        for k, v in subst.items():
            a = a.replace(k, v)
        return a

    cmd = [str(EXE_DIR / exe), "--ros-args", *[sub(a) for a in args]]
    cmd += ["-p", "autostart:=true", "-p", "time_mode:=realtime", "-p", "use_sim_time:=false"]
    out = subprocess.run(
        cmd,
        cwd=bad_dir,
        env=dict(ros_env, **{k: sub(v) for k, v in env.items()}),
        capture_output=True,
        text=True,
        timeout=240,
    )
    err = out.stderr
    assert out.returncode == 2 and "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1 and "configure failed: " in errors[0] and word in errors[0], err
    # Besides that line only the node's own log of the same failed transition.
    assert all(ln in errors or ("[ERROR]" in ln and word in ln) for ln in lines), err
