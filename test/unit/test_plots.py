"""The plots carry their data: checked through the matplotlib objects (labels, lines, markers), not pixels."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")


def test_step_figure_has_commands_on_their_own_axis_settle_bands_spec_and_thesis_marks(tmp_path):
    from sub_autopilot.design import closed_loop as cl
    from sub_autopilot.design.pipeline import thesis_designs
    from sub_autopilot.design.plots import plot_step
    from sub_autopilot.schedule import error_limits

    d = thesis_designs(analysis=False)[20.0]
    res = cl.continuous_step(d.A, d.B, d.C, d.G, d.H, limits=error_limits(20.0))
    path, axes = plot_step(res, tmp_path / "step.png", "step", speed_kt=20.0)
    assert path.read_bytes()[:4] == b"\x89PNG"
    assert [a.get_ylabel() for a in axes] == [
        "psi, deg",
        "z, ft (down)",
        "deflection (lag output), deg",
        "command (lag input), deg",
    ]
    # The commands (lag inputs) go far beyond the deflections: each has its own axis and scale.
    cmd = max(np.max(np.abs(ln.get_ydata())) for ln in axes[3].get_lines())
    dfl = max(np.max(np.abs(ln.get_ydata())) for ln in axes[2].get_lines())
    assert cmd > 2 * dfl
    lo, hi = axes[3].get_ylim()
    assert lo <= -cmd or hi >= cmd  # nothing runs off its axis
    for ax, ref, thesis_s in ((axes[0], 10.0, 28.0), (axes[1], 30.0, 54.0)):
        band = [p for p in ax.patches if "settle band" in p.get_label()]
        assert len(band) == 1
        b = band[0]  # a Rectangle (matplotlib >= 3.9) or a Polygon
        y = [b.get_y(), b.get_y() + b.get_height()] if hasattr(b, "get_height") else np.asarray(b.get_xy())[:, 1]
        assert np.isclose(min(y), 0.9 * ref) and np.isclose(max(y), 1.1 * ref)
        vlines = {ln.get_label(): ln.get_xdata()[0] for ln in ax.get_lines() if "settle" in ln.get_label()}
        assert vlines == {
            "spec settle time 200 s (Table 3.2)": 200.0,
            f"thesis settle {thesis_s:g} s (4.7.4)": thesis_s,
        }


def _cell(scenario, speed, verdict="PASS"):
    from sub_autopilot.sil.matrix import Cell

    t = np.linspace(0.0, 100.0, 101)
    run = SimpleNamespace(t=t, heading=np.radians(0.1 * t), depth=10.0 + 0.01 * t)
    return Cell(scenario=scenario, speed_kt=speed, run=run, verdict=verdict)


def test_matrix_grid_has_every_cell_with_labelled_degree_and_feet_axes(tmp_path):
    from sub_autopilot.sil.matrix import MatrixResult, grid_axes

    cells = [_cell(s, sp) for sp in (10.0, 20.0) for s in ("step", "turn", "dive")]
    cells += [_cell("speed_ramp", 5.0), _cell("turn_90", 20.0, "FAIL"), _cell("zigzag", 20.0)]
    cells.append(_cell("depth_300", 30.0, "ERROR"))
    cells[-1].run = None
    res = MatrixResult(cells=cells, backend="batch", variant="nominal", criteria_path="x")
    path, axes = grid_axes(res, tmp_path / "grid.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    with_data = {(c.scenario, c.speed_kt) for c in cells if c.run is not None}
    assert set(axes) == with_data  # every cell with data has its panel, the speed ramp included
    for heading_ax, depth_ax in axes.values():
        assert heading_ax.get_ylabel() == "heading change (deg)"
        assert depth_ax.get_ylabel() == "depth change (ft, down)"
        assert len(heading_ax.get_lines()) == 1 and len(depth_ax.get_lines()) == 1
        # degrees on one axis, feet on the other: 0.1 deg/s of heading, 0.01 m/s of depth
        assert np.isclose(heading_ax.get_lines()[0].get_ydata()[-1], 10.0)
        assert np.isclose(depth_ax.get_lines()[0].get_ydata()[-1], 1.0 / 0.3048)
    assert axes[("speed_ramp", 5.0)][0].get_title() == "speed_ramp 5 kt: PASS"
