"""The Foxglove layout of the graph, built in code with ``foxglove.layouts`` (foxglove-sdk).

``config/foxglove/sub_autopilot.json`` is this module's output (Foxglove: Layouts > Import
from file), for a recorded bag and for the live stream (``sub-sil run --foxglove PORT``,
``sub-foxglove BAG``): heading and depth against their references and the measurements,
surfaces against their commands, pitch, the controller's mode, its faults and the
diagnostics.  Every message path names a topic of the graph contract
(:mod:`sub_autopilot.graph`) and a field of its message (``test/unit/test_live_view.py``),
and the shipped file is what :func:`layout_json` gives (the same test).  SI, as on the
topics (rad, m).

Regenerate after a change: ``python -m sub_autopilot.foxglove_layout [PATH]`` (default: the
shipped file).  Needs foxglove-sdk (``requirements/ros.txt``); imported on use.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from . import graph

__all__ = ["PLOTS", "build_layout", "layout_json", "message_paths", "main"]

#: The plots: (title, y axis label, [(message path, legend label), ...]).
PLOTS = (
    (
        "Heading against its reference (rad)",
        "rad",
        [
            (f"{graph.STATE.name}.heading_unwrapped", "heading (truth, unwrapped)"),
            (f"{graph.CONTROLLER_STATUS.name}.heading_reference", "reference"),
            (f"{graph.MEASUREMENT.name}.heading", "measured"),
        ],
    ),
    (
        "Depth against its reference (m, down)",
        "m",
        [
            (f"{graph.STATE.name}.depth", "depth (truth)"),
            (f"{graph.CONTROLLER_STATUS.name}.depth_reference", "reference"),
            (f"{graph.MEASUREMENT.name}.depth", "measured"),
        ],
    ),
    (
        "Surfaces against commands (rad)",
        "rad",
        [
            (f"{graph.ACTUAL.name}.sternplane", "sternplane"),
            (f"{graph.ACTUAL.name}.rudder", "rudder"),
            (f"{graph.ACTUAL.name}.fairwater", "fairwater"),
            (f"{graph.COMMAND.name}.sternplane", "sternplane command"),
            (f"{graph.COMMAND.name}.rudder", "rudder command"),
        ],
    ),
    ("Pitch (rad)", "rad", [(f"{graph.STATE.name}.pitch", "pitch")]),
)
#: The controller's mode over time (state transitions).
MODE_PATH = f"{graph.CONTROLLER_STATUS.name}.mode"
#: The controller's active faults (raw messages).
FAULTS_PATH = f"{graph.CONTROLLER_STATUS.name}.faults"


def message_paths():
    """Every message path the layout names (``/topic.field``)."""
    return [p for _, _, series in PLOTS for p, _ in series] + [MODE_PATH, FAULTS_PATH]


def build_layout():
    """The layout as a ``foxglove.layouts.Layout``."""
    import foxglove.layouts as fl  # noqa: PLC0415

    def plot(title, unit, series):
        return fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=[fl.PlotSeries(value=p, label=label, timestamp_method="headerStamp") for p, label in series],
                y_axis_label=unit,
                show_legend=True,
                legend_display="floating",
                is_synced=True,
                x_axis_val="timestamp",
            ),
        )

    heading, depth, surfaces, pitch = (plot(*p) for p in PLOTS)
    mode = fl.StateTransitionsPanel(
        title="Controller mode",
        config=fl.StateTransitionsConfig(
            paths=[fl.StateTransitionsSeries(value=MODE_PATH, label="mode", timestamp_method="headerStamp")],
            is_synced=True,
        ),
    )
    faults = fl.RawMessagesPanel(title="Active faults", config=fl.RawMessagesConfig(topic_path=FAULTS_PATH))
    diagnostics = fl.DiagnosticsSummaryPanel(
        title="Diagnostics", config=fl.DiagnosticsSummaryConfig(topic_to_render=graph.DIAGNOSTICS.name)
    )

    def split(direction, *items):
        return fl.SplitContainer(direction=direction, items=[fl.SplitItem(proportion=w, content=c) for w, c in items])

    return fl.Layout(
        content=split(
            "column",
            (55, split("row", (1, heading), (1, depth))),
            (
                45,
                split(
                    "row",
                    (45, surfaces),
                    (25, pitch),
                    (30, split("column", (1, mode), (1, faults), (1, diagnostics))),
                ),
            ),
        )
    )


def layout_json() -> str:
    """The layout file's text (indented JSON, newline at the end)."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2) + "\n"


def main(argv=None) -> int:
    from sub_sim.config_data import config_file  # noqa: PLC0415

    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) > 1 or (argv and argv[0].startswith("-")):
        print("usage: python -m sub_autopilot.foxglove_layout [PATH]", file=sys.stderr)
        return 2
    out = Path(argv[0]) if argv else config_file("foxglove", "sub_autopilot.json", must_exist=False)
    try:
        out.write_text(layout_json(), encoding="utf-8")
    except ImportError as exc:
        print(f"foxglove_layout: needs foxglove-sdk ({exc})", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"foxglove_layout: cannot write {out}: {exc.strerror}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
