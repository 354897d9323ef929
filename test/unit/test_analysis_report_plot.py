"""The report figure: labelled axes, commands on their own axis, settle bands, spec and
settle times, the thesis's values on the thesis's cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from sub_autopilot.analysis.metrics import run_metrics
from sub_autopilot.analysis.report import _thesis_marks, run_figure
from sub_autopilot.analysis.run import OrderEvent, Run
from sub_sim.units import ft_to_m


def _run(scenario="step", speed_kt=20.0):
    """10 deg / 30 ft first-order steps at t = 0; deflections from trim (0) up to about 5 deg
    and back; commands 40x the deflections (as the input of the lag is)."""
    t = np.arange(0.0, 300.05, 0.1)
    psi = np.radians(10.0 * (1 - np.exp(-t / 30.0)))
    z = ft_to_m(100.0 + 30.0 * (1 - np.exp(-t / 40.0)))
    s = np.zeros((t.size, 3))
    shape = (np.exp(-t / 20.0) - np.exp(-t / 2.0)) / 0.7
    s[:, 0] = np.radians(5.0) * shape
    s[:, 2] = np.radians(-5.3) * shape
    return Run(
        t=t,
        heading=psi,
        depth=z,
        speed=np.full(t.size, speed_kt * 0.514444),
        surfaces=s,
        commands_t=t,
        commands=40.0 * s,
        orders=[
            OrderEvent(t=0.0, kind="heading", value=math.radians(10.0)),
            OrderEvent(t=0.0, kind="depth", value=ft_to_m(130.0)),
        ],
        meta={"scenario": scenario, "speed_kt": speed_kt, "source": "x.mcap"},
    )


def test_every_axis_is_labelled_and_commands_have_their_own():
    import matplotlib.pyplot as plt

    run = _run()
    fig = run_figure(run)
    try:
        labels = [a.get_ylabel() for a in fig.axes]
        assert len(labels) == 6 and all("(" in lab and ")" in lab for lab in labels), labels
        assert fig.axes[-1].get_xlabel() == "time (s)"
        surf, cmd = fig.axes[4], fig.axes[5]
        assert "command" in cmd.get_ylabel() and "actual" in surf.get_ylabel()
        # The ~212 deg command fits on its axis; the ~5 deg deflections are not squashed by it.
        d = np.degrees(run.surfaces)
        lo, hi = cmd.get_ylim()
        assert lo <= 40 * d.min() and hi >= 40 * d.max() and 40 * d.max() > 190.0
        lo, hi = surf.get_ylim()
        assert -40.0 < lo <= d.min() and d.max() <= hi < 40.0  # (the thesis marks widen it a little)
    finally:
        plt.close(fig)


def test_settle_bands_spec_and_settle_times_are_drawn():
    import matplotlib.pyplot as plt

    run = _run()
    m = run_metrics(run)
    fig = run_figure(run, metrics=m)
    try:
        for ax, kind, target, change in ((fig.axes[0], "heading", 10.0, 10.0), (fig.axes[1], "depth", 130.0, 30.0)):
            (rec,) = [r for r in m["orders"] if r["kind"] == kind]
            bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
            assert bands, kind
            ys = bands[0].get_paths()[0].vertices[:, 1]
            assert min(ys) == pytest.approx(target - 0.1 * change) and max(ys) == pytest.approx(target + 0.1 * change)
            xs = {round(float(line.get_xdata()[0]), 6) for line in ax.get_lines() if len(set(line.get_xdata())) == 1}
            assert round(rec["spec_time_s"], 6) in xs, (kind, xs)  # Table 3.2 at 20 kt: 200 s
            assert round(rec["settle_s"], 6) in xs, (kind, xs)
        legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "+-10 % settle band" in legend and "spec time (Table 3.2)" in legend
    finally:
        plt.close(fig)


def test_thesis_values_are_marked_on_the_thesis_cases_only():
    marks = _thesis_marks(_run("step", 20.0))
    settle = sorted(
        (k, t)
        for k, t, y, err, lab in marks
        if err == 0.0 and k in ("heading", "depth") and y in (pytest.approx(10.0), pytest.approx(130.0))
    )
    # Section 4.7.4 (Figure 4.13): heading settles at 71 s, depth at 78 s.
    assert ("heading", 71.0) in settle and ("depth", 78.0) in settle
    assert any(k == "surfaces" for k, *_ in marks)  # 4.5 deg rudder at 7 s
    assert all("thesis 4.7.4" in lab or "thesis" in lab for *_, lab in marks)
    assert _thesis_marks(_run("step", 11.0)) == [] and _thesis_marks(_run("nosuch", 20.0)) == []
    import matplotlib.pyplot as plt

    fig = run_figure(_run("step", 20.0))
    try:
        legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert any(t.startswith("thesis 4.7.4") for t in legend), legend
    finally:
        plt.close(fig)
