"""``sub-analyze``: judge a recorded run against a criteria file; replay a bag.

Usage::

    sub-analyze BAG [--criteria FILE] [--out DIR] [--json] [--no-plot] [--allow-incomplete]
    sub-analyze replay BAG [--tolerance-deg X] [--schedule FILE...] [--set NAME=VALUE] [--json]

Exit codes
    0  every criterion passed (replay: commands reproduced within the tolerance)
    1  a criterion failed
    2  usage error or unusable criteria file
    3  unreadable bag: not MCAP, corrupt, or truncated with nothing usable
    4  the bag lacks expected topics (the message names them)
    5  replay: recomputed commands differ from the recorded ones by more than the tolerance
    6  replay: the bag does not carry what a replay needs (commands, measurements, parameters)
    7  INCOMPLETE: the bag was not closed properly or does not cover the duration of its run
       description, and no criterion failed (``--allow-incomplete``: judged on what it holds)

A truncated or short bag is analysed on what it holds; a criterion the missing data could
still change is ``undecided`` (never a pass), and the verdict is INCOMPLETE (exit 7) unless a
criterion failed (exit 1) or ``--allow-incomplete`` is given.  An open-ended run (no duration
in its run description) is judged on what it holds, and the report says so.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import ConfigError

__all__ = ["main", "analyze"]

EXIT_PASS, EXIT_FAIL, EXIT_USAGE, EXIT_UNREADABLE, EXIT_MISSING = 0, 1, 2, 3, 4
EXIT_REPLAY_DIFF, EXIT_REPLAY_UNUSABLE, EXIT_INCOMPLETE = 5, 6, 7


def analyze(bag, criteria_path=None, out_dir=None, plot=True, allow_incomplete=False):
    """Read ``bag``, compute metrics, check criteria, write the report.

    Returns ``(run, metrics, results, paths)``; raises the errors of
    :func:`~sub_autopilot.analysis.bag.read_bag` and
    :class:`~sub_autopilot.analysis.criteria.CriteriaError`.
    """
    from .bag import read_bag
    from .criteria import check, load_criteria, mark_incomplete
    from .metrics import run_metrics
    from .report import write_report

    crit = load_criteria(criteria_path)
    run = read_bag(bag)
    metrics = run_metrics(run)
    results = mark_incomplete(check(metrics, crit), metrics, run.meta)
    paths = {}
    if out_dir is not None:
        paths = write_report(
            run,
            metrics,
            results,
            out_dir,
            stem=Path(bag).stem,
            criteria_name=crit.path,
            plot=plot,
            allow_incomplete=allow_incomplete,
        )
    return run, metrics, results, paths


def _default_out(bag):
    p = Path(bag)
    return p.with_name(p.stem + "_report")


def _main_analyze(argv):
    ap = argparse.ArgumentParser(
        prog="sub-analyze",
        description="Check a recorded run (a rosbag2 bag: directory, .mcap or .db3) against a criteria file (default: the "
        "thesis's chapter 3 specifications) and write a Markdown/JSON/PNG report. "
        "`sub-analyze replay BAG` re-runs the controller on the bag.",
        epilog="exit codes: 0 pass, 1 criterion failed, 2 usage/criteria error, 3 unreadable bag, 4 missing topics, "
        "7 incomplete bag (not closed properly, or shorter than its run's duration)",
    )
    ap.add_argument(
        "bag",
        help="the recorded run: a rosbag2 bag directory (metadata.yaml + "
        "storage files), an .mcap file or a sqlite3 .db3 file",
    )
    ap.add_argument("--criteria", help="criteria YAML (default config/criteria/thesis.yaml)")
    ap.add_argument("--out", help="report directory (default: <bag>_report next to the bag)")
    ap.add_argument("--json", action="store_true", help="print the JSON report on stdout")
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG")
    ap.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="judge an incomplete bag on what it holds (undecided criteria are reported, not counted as passes)",
    )
    a = ap.parse_args(argv)
    from .bag import BagError
    from .criteria import CriteriaError
    from .report import json_report, markdown_report, verdict

    out = Path(a.out) if a.out else _default_out(a.bag)
    try:
        run, metrics, results, paths = analyze(
            a.bag, a.criteria, out, plot=not a.no_plot, allow_incomplete=a.allow_incomplete
        )
    except CriteriaError as e:
        print(f"sub-analyze: criteria: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BagError as e:
        print(f"sub-analyze: {e}", file=sys.stderr)
        return e.exit_code
    except OSError as e:
        print(f"sub-analyze: cannot write the report to {out}: {e}", file=sys.stderr)
        return EXIT_USAGE
    for w in run.meta.get("warnings", []):
        print(f"sub-analyze: warning: {w}", file=sys.stderr)
    crit_name = str(a.criteria or "thesis (config/criteria/thesis.yaml)")
    if a.json:
        print(json.dumps(json_report(run, metrics, results, crit_name, a.allow_incomplete), indent=2))
    else:
        print(markdown_report(run, metrics, results, crit_name, a.allow_incomplete))
        print("report: " + ", ".join(str(p) for p in paths.values()))
    v = verdict(results, a.allow_incomplete)
    if v == "PASS" and not run.meta.get("complete", True) and not a.allow_incomplete:
        v = "INCOMPLETE"  # (no criterion to mark: still not a pass)
    return {"FAIL": EXIT_FAIL, "INCOMPLETE": EXIT_INCOMPLETE}.get(v, EXIT_PASS)


def _main_replay(argv):
    ap = argparse.ArgumentParser(
        prog="sub-analyze replay",
        description="Run the controller core (sub_autopilot.autopilot.Autopilot, built from the "
        "parameters in the bag's metadata) on the bag's recorded measurements, actual "
        "deflections and orders, and compare its commands with the recorded ones.",
        epilog="exit codes: 0 within tolerance, 3 unreadable bag, 4 missing topics, "
        "5 difference above tolerance, 6 bag not replayable",
    )
    ap.add_argument("bag", help="the recorded run: a rosbag2 bag directory, an .mcap or a .db3 file")
    ap.add_argument(
        "--tolerance-deg", type=float, default=1e-6, help="largest acceptable command difference, deg (default 1e-6)"
    )
    ap.add_argument(
        "--schedule",
        nargs="+",
        metavar="FILE",
        help="replay with these gains instead (design records or one schedule file)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a recorded controller parameter (YAML value), e.g. estimator_input=commanded",
    )
    ap.add_argument(
        "--params",
        metavar="FILE",
        help="the nodes' parameters (YAML {node: {name: value}} or a ROS 2 params "
        "file such as config/params/controller.yaml) instead of the recorded "
        "ones; needed for a bag without run description",
    )
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    import yaml

    from .bag import BagError, read_bag
    from .replay import ReplayError, replay_run
    from .report import to_jsonable

    overrides = {}
    for item in a.set:
        if "=" not in item:
            ap.error(f"--set needs NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        overrides[k.strip()] = yaml.safe_load(v)
    try:
        run = read_bag(a.bag)
        schedule = None
        if a.schedule:
            from .replay import load_schedule

            try:
                schedule = load_schedule(a.schedule)
            except (OSError, ValueError, KeyError) as e:
                print(f"sub-analyze replay: cannot load --schedule {a.schedule}: {e}", file=sys.stderr)
                return EXIT_USAGE
        params = None
        try:
            params = _replay_parameters(a.params, overrides)
        except ConfigError as e:
            print(f"sub-analyze replay: {e}", file=sys.stderr)
            return EXIT_USAGE
        res = replay_run(run, schedule=schedule, overrides=overrides, parameters=params)
    except BagError as e:
        print(f"sub-analyze replay: {e}", file=sys.stderr)
        return e.exit_code
    except ReplayError as e:
        print(f"sub-analyze replay: {e}", file=sys.stderr)
        return EXIT_REPLAY_UNUSABLE
    for w in run.meta.get("warnings", []) + res.warnings:
        print(f"sub-analyze replay: warning: {w}", file=sys.stderr)
    ok = res.max_diff_deg <= a.tolerance_deg
    if a.json:
        print(
            json.dumps(
                to_jsonable(res.summary() | {"tolerance_deg": a.tolerance_deg, "within_tolerance": ok}), indent=2
            )
        )
    else:
        print(res.text())
        print(f"tolerance {a.tolerance_deg:g} deg: {'OK' if ok else 'EXCEEDED'}")
    return EXIT_PASS if ok else EXIT_REPLAY_DIFF


def _replay_parameters(path, overrides):
    """``--params`` (None if not given) and ``--set`` checked against the controller's parameter
    definitions (:mod:`sub_autopilot.nodes.config`): ConfigError, one line, for an unreadable
    file, an unknown name or a value of the wrong type or range."""
    from sub_sim.config_data import read_yaml

    from ..nodes.config import check_node_parameters

    check_node_parameters("controller", overrides, "--set")
    if not path:
        return None
    params = read_yaml(path, "--params", ConfigError) or {}
    if not isinstance(params, dict):
        raise ConfigError(f"--params {path} is not a YAML mapping")
    for key in ("controller", "/controller"):
        sec = params.get(key)
        if isinstance(sec, dict):
            sec = sec.get("ros__parameters", sec)
            if isinstance(sec, dict):
                check_node_parameters("controller", sec, f"--params {path}")
    return params


def main(argv=None):
    """Entry point of ``sub-analyze``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "replay":
        return _main_replay(argv[1:])
    return _main_analyze(argv)


if __name__ == "__main__":
    sys.exit(main())
