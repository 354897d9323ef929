"""The thesis figures file (transcription checked against the thesis text) and our values."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from sub_autopilot.analysis.run import OrderEvent, Run
from sub_autopilot.analysis.thesis_figures import load_thesis_figures, our_value, side_by_side, side_by_side_markdown
from sub_sim.units import ft_to_m, kt_to_mps

# The thesis text beside the repository (../shared/thesis, as laid out for developers and CI).
THESIS = (
    Path(__file__).resolve().parents[3]
    / "shared"
    / "thesis"
    / "milliken-1984-multivariable-control-of-an-underwater-vehicle.txt"
)
DT = 0.1


def _section_text(text, number):
    """Text of section ``number`` (e.g. '4.7.4') up to the next numbered heading."""
    lines = text.splitlines()
    start = [i for i, ln in enumerate(lines) if re.match(rf"^{re.escape(number)}\s+[A-Z]", ln)]
    assert start, f"section {number} not found"
    body = []
    for ln in lines[start[-1] + 1 :]:
        if re.match(r"^\d\.\d(\.\d)?\s+[A-Z]", ln):
            break
        body.append(ln)
    return "\n".join(body)


def test_every_nonzero_figure_appears_in_its_thesis_section():
    if not THESIS.exists():
        pytest.skip("thesis text not on this machine")
    text = THESIS.read_text()
    doc = load_thesis_figures()
    n = 0
    for e in doc["entries"]:
        sec = _section_text(text, e["section"])
        for f in e["figures"]:
            if f["value"] == 0:
                continue  # "essentially zero" / "practically no": qualitative
            s = f"{f['value']:g}"
            assert re.search(rf"(?<![\d.]){re.escape(s)}(?![\d])", sec), (
                f"{e['id']} {f['quantity']}: {s} not in section {e['section']}"
            )
            n += 1
    assert n >= 80, f"only {n} figures transcribed"


def _turn_run(speed_kt=20.0, lag_s=20.0, bump_ft=3.3, t_end=300.0):
    t = np.arange(0, t_end + DT / 2, DT)
    psi = np.clip(0.3 * (t - lag_s), 0, 30)
    z = 150 + bump_ft * np.sin(np.pi * np.clip(t, 0, 200) / 200)
    n = t.size
    return Run(
        t=t,
        heading=np.radians(psi),
        depth=ft_to_m(z),
        speed=np.full(n, kt_to_mps(speed_kt)),
        surfaces=np.zeros((n, 3)),
        orders=[OrderEvent(0.0, "heading", math.radians(30), True, math.radians(0.3))],
        meta={"speed_kt": speed_kt},
    )


def test_our_values_for_a_delayed_ramp_turn():
    run = _turn_run()
    # 29 deg reached when 0.3 (t - 20) = 29: t = 116.67 s, 16.67 s after the ramp's end at 100 s.
    assert our_value(run, {"quantity": "within_after_ramp_s", "kind": "heading", "band": 1.0}) == pytest.approx(
        16.7, abs=DT
    )
    assert our_value(run, {"quantity": "value_at", "kind": "heading", "at_s": 300}) == pytest.approx(30.0)
    assert our_value(run, {"quantity": "max_depth_excursion", "kind": "heading"}) == pytest.approx(3.3, abs=1e-3)
    assert our_value(run, {"quantity": "depth_excursion_at", "kind": "heading", "at_s": 100}) == pytest.approx(
        3.3, abs=1e-3
    )
    # Longer than the run: not available rather than extrapolated.
    assert our_value(run, {"quantity": "value_at", "kind": "heading", "at_s": 600}) is None


def test_side_by_side_rows_pair_thesis_and_ours():
    rows = side_by_side({("turn", 20.0): _turn_run()})
    mine = [r for r in rows if r["id"] == "20kt_turn"]
    exc = [r for r in mine if r["quantity"] == "max_depth_excursion"][0]
    assert exc["thesis"] == 3.3 and exc["section"] == "4.7.5", "thesis 4.7.5: 3.3 ft"
    assert exc["ours"] == pytest.approx(3.3, abs=1e-3)
    missing = [r for r in rows if r["id"] == "7kt_turn"]
    assert missing and all(r["ours"] is None for r in missing)
    md = side_by_side_markdown(rows)
    assert "| 4.7.5 | 4.14 | 20 | turn |" in md
