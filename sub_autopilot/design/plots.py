"""The thesis's singular-value figures as PNG files (Milliken 1984, Figures 2.6, 4.7-4.12, 5.7-5.10).

Each figure plots the singular values (dB) of one transfer matrix against
frequency (rad/s, log axis) with the 0 dB crossovers marked, computed from the
corrected thesis models and the reproduced designs.  A step-response figure of
the 20 kt linear loop (section 4.7.4) is written as well.  Uses matplotlib's
Agg backend (no display needed).
"""

from __future__ import annotations

import os

import numpy as np

from . import analysis as an

__all__ = ["FIGURES", "plot_sv", "plot_step", "plot_schedule", "write_all"]

#: Figure number -> (speed kt, what, title).
FIGURES = {
    "2.6": (20.0, "plant", "Singular values of the twenty knot open-loop plant"),
    "4.7": (20.0, "augmented", "Singular values of the twenty knot augmented plant"),
    "4.8": (20.0, "fol", "Singular values of G_FOL(s), L = 0.1 C'"),
    "4.9": (20.0, "kf", "Singular values of G_KF(s)"),
    "4.10": (20.0, "loop", "Singular values of the compensated open-loop system T(s)"),
    "4.11": (20.0, "rd", "Singular values of [I + T(jw)]"),
    "4.12": (20.0, "ird", "Singular values of [I + T^-1(jw)]"),
    "5.7": (10.0, "plant", "Singular values of the ten knot open-loop plant"),
    "5.8": (10.0, "loop", "Singular values of the compensated ten knot system"),
    "5.9": (5.0, "plant", "Singular values of the five knot open-loop plant"),
    "5.10": (5.0, "loop", "Singular values of the compensated five knot system"),
}

_OMEGA = np.logspace(-4, 1, 1001)


def _system(design, what):
    A, B, C, G, H = design.A, design.B, design.C, design.G, design.H
    n = A.shape[0]
    if what == "plant":
        return an.plant_ss(A[: n - 2, : n - 2], A[: n - 2, n - 2 :], C[:, : n - 2])
    if what == "augmented":
        return an.plant_ss(A, B, C)
    if what == "fol":
        return an.fol_ss(A, C, np.sqrt(design.params["mu"]) * C.T)
    if what == "kf":
        return an.kf_ss(A, C, H)
    return an.loop_ss(A, B, C, G, H)


def plot_sv(design, what, title, path, omega=None):
    """Plot the singular values of ``what`` for ``design`` and save a PNG at ``path``.

    ``what`` is ``plant``, ``augmented``, ``fol``, ``kf``, ``loop``, ``rd`` (I+T) or ``ird`` (I+T^-1).
    """
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    omega = _OMEGA if omega is None else omega
    if what in ("rd", "ird"):
        loop = _system(design, "loop")
        sv = an.return_difference_sv(loop, omega) if what == "rd" else an.inverse_return_difference_sv(loop, omega)
        xo = []
    else:
        sys_ = _system(design, what)
        sv = an.singular_values(sys_, omega)
        xo = an.crossovers(sys_, omega)
    fig, ax = plt.subplots(figsize=(7.0, 4.8), dpi=110)
    for i, label in enumerate(("sigma_max", "sigma_min")[: sv.shape[1]]):
        ax.semilogx(omega, 20.0 * np.log10(sv[:, i]), label=label)
    ax.axhline(0.0, color="0.4", lw=0.8)
    for i, w in enumerate(xo):
        if w is not None:
            ax.axvline(w, color="0.6", ls="--", lw=0.8)
            ax.annotate(
                f"{('sigma_max', 'sigma_min')[i]} crossover {w:.3g} rad/s",
                (w, 0.0),
                xytext=(6, 8 + 14 * i),
                textcoords="offset points",
                fontsize=8,
            )
    if what in ("rd", "ird"):
        m = design.margins
        key = "alpha" if what == "rd" else "beta"
        if key in m and np.isfinite(m.get(key + "_rad_s", np.nan)):
            ax.plot([m[key + "_rad_s"]], [20.0 * np.log10(m[key])], "kv", ms=5)
        ax.set_title(f"{title}\nmin sigma_min = {m.get(key, float('nan')):.3f}", fontsize=10)
    else:
        ax.set_title(title, fontsize=10)
    ax.set_xlabel("frequency, rad/s")
    ax.set_ylabel("singular values, dB")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    ax.text(0.01, 0.01, f"{design.speed_kt:g} kt, psi in rad, z in ft", transform=ax.transAxes, fontsize=7, color="0.4")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


#: The thesis's entry (config/criteria/thesis_figures.yaml) that the 20 kt step figure twins.
STEP_TWIN = "20kt_step_linear"
#: Settling band: within 10 % of the ordered change (Table 3.2's settle times).
SETTLE_BAND = 0.10


def _step_marks(speed_kt):
    """``(spec settle time s, {kind: thesis settle s})`` for the step figure: the chapter 3
    specification (config/criteria/thesis.yaml, Table 3.2) and the thesis's own values
    (config/criteria/thesis_figures.yaml, :data:`STEP_TWIN`)."""
    from ..analysis.criteria import load_criteria  # noqa: PLC0415
    from ..analysis.thesis_figures import load_thesis_figures  # noqa: PLC0415

    spec = float(load_criteria().tables["settle_time_s"](speed_kt))
    entry = [e for e in load_thesis_figures()["entries"] if e["id"] == STEP_TWIN][0]
    thesis = {f["kind"]: float(f["value"]) for f in entry["figures"] if f["quantity"] == "settle_s"}
    return spec, thesis


def plot_step(res, path, title, speed_kt=20.0):
    """The step response ``res`` (:class:`~sub_autopilot.design.closed_loop.StepResult`) as a PNG:
    heading and depth with their references and the +-10 % settle bands, the thesis's settle
    times and the chapter 3 spec time marked; the deflections (lag outputs) and the commands
    (lag inputs, which reach far beyond the travel) on axes of their own.  Returns the figure's
    path and its axes (for tests)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    spec_s, thesis = _step_marks(speed_kt)
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 9.5), dpi=110, sharex=True)
    rows = (
        ("heading", np.degrees(res.psi_rad), float(np.degrees(res.psi_step_rad)), "psi, deg"),
        ("depth", res.z_ft, float(res.z_step_ft), "z, ft (down)"),
    )
    for ax, (kind, y, ref, label) in zip(axes, rows):
        ax.plot(res.t, y, label=kind)
        ax.axhline(ref, color="0.3", lw=0.8, ls="--", label="reference")
        band = SETTLE_BAND * abs(ref)
        ax.axhspan(ref - band, ref + band, color="tab:green", alpha=0.12, label="+-10 % settle band")
        ax.axvline(spec_s, color="tab:red", lw=0.9, ls=":", label=f"spec settle time {spec_s:g} s (Table 3.2)")
        if kind in thesis:
            ax.axvline(thesis[kind], color="k", lw=0.9, ls="-.", label=f"thesis settle {thesis[kind]:g} s (4.7.4)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7, loc="lower right")
    axes[2].plot(res.t, np.degrees(res.sternplane_rad), label="sternplane")
    axes[2].plot(res.t, np.degrees(res.rudder_rad), label="rudder")
    axes[2].set_ylabel("deflection (lag output), deg")
    axes[2].legend(fontsize=7)
    axes[3].plot(res.t, np.degrees(res.command_rad[:, 0]), label="sternplane command")
    axes[3].plot(res.t, np.degrees(res.command_rad[:, 1]), label="rudder command")
    axes[3].set_ylabel("command (lag input), deg")
    axes[3].set_xlabel("time, s")
    axes[3].legend(fontsize=7)
    axes[0].set_title(title, fontsize=9)
    for a in axes:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path, axes


def _plot_step(design, path):
    from ..schedule import error_limits  # noqa: PLC0415
    from . import closed_loop as cl  # noqa: PLC0415

    res = cl.continuous_step(design.A, design.B, design.C, design.G, design.H, limits=error_limits(20.0))
    m = cl.step_metrics(res)
    title = (
        f"20 kt linear step 10 deg / 30 ft, error limits 10 deg / 10 ft: settle "
        f"{m['heading_settle_s']:.0f} s / {m['depth_settle_s']:.0f} s (thesis 4.7.4: marked)"
    )
    return plot_step(res, path, title, speed_kt=20.0)[0]


def plot_schedule(schedules, path, step_kt=0.5, lo=5.0, hi=30.0):
    """Margins and key gains of gain schedules against speed, saved as a PNG at ``path``.

    Parameters
    ----------
    schedules : dict
        Label -> ``(GainSchedule, plant_at or None)``; ``plant_at(speed) -> (A, B, C)`` closes
        the loop on that plant (e.g. the linearized nonlinear plant), ``None`` on the scheduled model.
    step_kt, lo, hi : float
        Speed grid, kt.
    """
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from .pipeline import grid_table  # noqa: PLC0415

    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.5), dpi=110, sharex=True)
    for label, (sched, plant_at) in schedules.items():
        rows = grid_table(sched, lo=lo, hi=hi, step=step_kt, plant_at=plant_at)
        sp = [r["speed_kt"] for r in rows]
        (line,) = axes[0].plot(sp, [r["additive_gm_db"][1] for r in rows], label=f"{label}: upper GM")
        axes[0].plot(
            sp, [r["additive_gm_db"][0] for r in rows], color=line.get_color(), ls="--", label=f"{label}: lower GM"
        )
        axes[1].plot(sp, [r["additive_pm_deg"] for r in rows], label=label)
        fine = np.arange(lo, hi + 1e-9, 0.05)
        g = np.array([sched.at(v)[1] for v in fine])
        axes[2].plot(fine, g[:, 0, 9], color=line.get_color(), label=f"{label}: G(1,10) z")
        axes[2].plot(fine, -g[:, 1, 8], color=line.get_color(), ls=":", label=f"{label}: -G(2,9) psi")
        axes[2].plot(sched.speeds_kt, [d.G[0, 9] for d in sched.designs], "o", color=line.get_color(), ms=3)
    axes[0].set_ylabel("additive GM, dB")
    axes[1].set_ylabel("additive PM, deg")
    axes[2].set_ylabel("integral gains (sqrt q)")
    axes[2].set_xlabel("speed, kt (design points marked)")
    axes[0].set_title("Scheduled compensator against speed (eqs. 3.10-3.11; section 5.5)", fontsize=10)
    for a in axes:
        a.grid(True, lw=0.3)
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_all(out_dir, designs=None, schedules=True) -> list:
    """Write every figure of :data:`FIGURES` (``fig_<n>.png``) and ``step_20kt.png`` to ``out_dir``.

    With ``schedules``, also ``schedule_margins.png``: the thesis schedule on its own models and
    the default (plant-matched) schedule on the linearized nonlinear plant, every 0.5 kt.
    """
    from .pipeline import thesis_designs  # noqa: PLC0415

    designs = designs or thesis_designs(analysis=False)
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for num, (speed, what, title) in FIGURES.items():
        path = os.path.join(out_dir, f"fig_{num.replace('.', '_')}.png")
        paths.append(plot_sv(designs[speed], what, f"Figure {num}: {title}", path))
    paths.append(_plot_step(designs[20.0], os.path.join(out_dir, "step_20kt.png")))
    if schedules:
        from sub_sim.linearize import linearize  # noqa: PLC0415
        from sub_sim.plant import NonlinearPlant  # noqa: PLC0415
        from ..schedule import GainSchedule  # noqa: PLC0415
        from .ltr import augment  # noqa: PLC0415

        plant = NonlinearPlant()
        scheds = {
            "thesis (5/10/20 kt)": (GainSchedule(designs.values()), None),
            "default (plant-matched)": (GainSchedule.default(), lambda v: augment(linearize(plant, v))),
        }
        paths.append(plot_schedule(scheds, os.path.join(out_dir, "schedule_margins.png")))
    return paths
