"""Gain schedule of section 5.5: A, G and H interpolated linearly in speed.

Between two design speeds every entry of the augmented ``A`` (12x12), the
control gain ``G`` (2x12) and the filter gain ``H`` (12x2) is interpolated
linearly (the thesis: "at two fifths of the difference between the matrices at
ten and five knots plus the five knot matrices" for 7 kt).  Outside the
design range the nearest design is used (clamped, never extrapolated), which
gives the thesis's "twenty knot design above twenty knots".  The result is
continuous in speed (piecewise linear, no jump at design points).  ``B`` and
``C`` of the augmented model are the same at every speed (the lag input matrix
and the psi/z output matrix) and are checked to be so.

Designs with integral action (14 states, :mod:`sub_autopilot.design.ltr`) also
carry their PI corner ``wi`` (interpolated like the matrices) and a turn
feedforward table (:mod:`sub_autopilot.design.feedforward`), looked up by
:meth:`GainSchedule.feedforward`.  A schedule mixes neither: every design has
the same number of states.

Speeds are knots; matrices are in thesis units (see :mod:`sub_autopilot.design.ltr`).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from .errors import ConfigError

__all__ = ["GainSchedule", "error_limits", "SCHEDULES", "resolve_schedule", "load_schedule"]

#: Named schedules (``--schedule``, the controller's ``schedule`` parameter): file in config/designs.
SCHEDULES = {
    "plant": "default_schedule.yaml",  # designs at the plant's own linearization, with integral action
    "thesis": "thesis_schedule.yaml",  # the thesis's 5/10/20 kt designs (section 5.5)
    "plant-noint": "plant_noint/schedule.yaml",  # wave-1 plant designs without integral action (before/after)
}


def resolve_schedule(name) -> str:
    """Path of a schedule: a name of :data:`SCHEDULES` or a path to a schedule file or design record.

    Raises ConfigError (a ValueError) with a one-line reason when it does not exist.
    """
    from .design.records import config_dir, resolve_design_path  # noqa: PLC0415
    import os  # noqa: PLC0415

    text = os.fspath(name) if not isinstance(name, str) else name
    if text in SCHEDULES:
        return os.path.join(config_dir(), SCHEDULES[text])
    try:
        return resolve_design_path(text)
    except FileNotFoundError:
        raise ConfigError(f"schedule {text!r} is neither one of {sorted(SCHEDULES)} nor an existing file") from None


def load_schedule(name) -> "GainSchedule":
    """:class:`GainSchedule` of :func:`resolve_schedule` ``(name)``.

    ConfigError (a ValueError), one line naming the file, when the schedule or one of its
    records is missing, unreadable or invalid (:mod:`sub_autopilot.design.records`: a speed
    outside 5-30 kt or not that of its model), or the records do not make one schedule.
    """
    path = resolve_schedule(name)
    try:
        return GainSchedule.from_records(path)
    except (OSError, ValueError, TypeError, KeyError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError(msg if path in msg else f"schedule {path}: {msg}") from None


def error_limits(speed_kt: float):
    """The thesis's error limits at ``speed_kt`` (sections 4.7.3, 5.3, 5.5).

    Returns
    -------
    (psi_limit_rad, z_limit_ft) : tuple of float
        10 deg and 10 ft at 15 kt and above, 5 deg and 4 ft below.  The caller
        clips ``reference - measured`` to +-these before calling the compensator.
    """
    s = float(speed_kt)
    if not math.isfinite(s):
        raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
    if s >= 15.0:
        return math.radians(10.0), 10.0
    return math.radians(5.0), 4.0


class GainSchedule:
    """Piecewise-linear schedule of (A, G, H) over speed.

    Parameters
    ----------
    designs : sequence of Design (or objects with ``speed_kt, A, B, C, G, H``)
        At least one design; speeds must be distinct and finite.  They are sorted by speed.
    tol : float
        Relative tolerance for "B and C are the same at every speed".

    Attributes
    ----------
    speeds_kt : tuple of float
        Design speeds, ascending.
    B : (n, 2) ndarray
        Augmented input matrix common to all designs.
    C : (2, n) ndarray
        Output matrix common to all designs.
    """

    def __init__(self, designs, tol: float = 1e-9):
        designs = sorted(list(designs), key=lambda d: float(d.speed_kt))
        if not designs:
            raise ValueError("GainSchedule needs at least one design, got none")
        speeds = [float(d.speed_kt) for d in designs]
        if not all(math.isfinite(s) for s in speeds):
            raise ValueError(f"design speeds must be finite, got {speeds}")
        if len(set(speeds)) != len(speeds):
            raise ValueError(f"design speeds must be distinct, got {speeds}")
        self.designs = tuple(designs)
        self.speeds_kt = tuple(speeds)
        self.B = np.array(designs[0].B, dtype=float)
        self.C = np.array(designs[0].C, dtype=float)
        n = self.B.shape[0]
        for d in designs:
            for name, ref in (("B", self.B), ("C", self.C)):
                m = np.asarray(getattr(d, name), dtype=float)
                if m.shape != ref.shape or not np.allclose(m, ref, rtol=tol, atol=tol * np.max(np.abs(ref))):
                    raise ValueError(
                        f"design at {d.speed_kt} kt has a different {name} from the one at "
                        f"{speeds[0]} kt; the schedule needs the same {name} at every speed"
                    )
            if np.shape(d.A) != (n, n) or np.shape(d.G) != (2, n) or np.shape(d.H) != (n, 2):
                raise ValueError(
                    f"design at {d.speed_kt} kt: A, G, H shapes {np.shape(d.A)}, {np.shape(d.G)}, "
                    f"{np.shape(d.H)} do not match n = {n}"
                )
        self._A = np.array([np.asarray(d.A, float) for d in designs])
        self._G = np.array([np.asarray(d.G, float) for d in designs])
        self._H = np.array([np.asarray(d.H, float) for d in designs])
        self._u0 = np.array([_trim_u0(d) for d in designs])
        self._wi = np.array(
            [float((getattr(d, "params", None) or {}).get("integrator_rad_s", 0.0) or 0.0) for d in designs]
        )
        has = self._wi > 0.0
        if np.any(has) and not np.all(has):
            raise ValueError(
                f"designs at {[s for s, h in zip(speeds, has) if h]} kt have integral action and "
                f"those at {[s for s, h in zip(speeds, has) if not h]} kt do not; a schedule needs one kind"
            )
        self.integral = bool(np.all(has))
        if self.integral and n != 14:
            raise ValueError(f"designs with integral action must have 14 states, got {n}")
        ffs = [getattr(d, "feedforward", None) or {} for d in designs]
        self._ff = None
        if any(ffs):
            if not all(ffs):
                raise ValueError("some designs have a feedforward table and some do not; a schedule needs one kind")
            self._ff = [
                (
                    list(map(float, f["turn_rate_rad_s"])),
                    list(map(float, f["sternplane_rad"])),
                    list(map(float, f["rudder_rad"])),
                )
                for f in ffs
            ]
        lags = {float((getattr(d, "params", None) or {}).get("lag_rad_s", 0.1)) for d in designs}
        if len(lags) != 1:
            raise ValueError(f"designs assume different actuator lags {sorted(lags)} rad/s")
        self.lag_rad_s = lags.pop()

    @classmethod
    def from_records(cls, paths) -> "GainSchedule":
        """Schedule from YAML design records (:func:`sub_autopilot.design.records.load_record`).

        ``paths`` is a list of record files, or one file: a schedule file (``records: [...]``) or a
        single design record (a schedule of one design).  A one-element list is read the same way.
        """
        from .design.records import is_schedule_file, load_record, load_schedule_paths  # noqa: PLC0415

        if isinstance(paths, (str, bytes)) or hasattr(paths, "__fspath__"):
            paths = [paths]
        paths = list(paths)
        if len(paths) == 1 and is_schedule_file(paths[0]):
            paths = load_schedule_paths(paths[0])
        return cls([load_record(p) for p in paths])

    @classmethod
    def default(cls) -> "GainSchedule":
        """The schedule listed in ``config/designs/default_schedule.yaml``."""
        from .design.records import default_schedule_path  # noqa: PLC0415

        return cls.from_records(default_schedule_path())

    @property
    def n_states(self) -> int:
        """Number of compensator states."""
        return self.B.shape[0]

    @property
    def speed_range_kt(self):
        """(lowest, highest) design speed, knots."""
        return self.speeds_kt[0], self.speeds_kt[-1]

    def clamp(self, speed_kt: float):
        """``(speed used, clamped)``: ``speed_kt`` limited to :attr:`speed_range_kt`.

        Raises ``ValueError`` for a non-finite speed.
        """
        s = float(speed_kt)
        if not math.isfinite(s):
            raise ValueError(f"speed_kt must be finite, got {speed_kt!r}")
        lo, hi = self.speed_range_kt
        if s < lo:
            return lo, True
        if s > hi:
            return hi, True
        return s, False

    def bracket(self, speed_kt: float):
        """``(i, w)`` such that the scheduled matrices are ``(1 - w) M[i] + w M[i + 1]``.

        For one design, or at the ends, ``w`` is 0 and ``i`` the nearest design.
        """
        s, _ = self.clamp(speed_kt)
        sp = self.speeds_kt
        if len(sp) == 1 or s <= sp[0]:
            return 0, 0.0
        if s >= sp[-1]:
            return len(sp) - 2, 1.0
        i = bisect.bisect_right(sp, s) - 1
        return i, (s - sp[i]) / (sp[i + 1] - sp[i])

    def at(self, speed_kt: float):
        """Scheduled ``(A, G, H)`` at ``speed_kt`` (clamped to :attr:`speed_range_kt`).

        Returns fresh arrays: A (n, n), G (2, n), H (n, 2).
        """
        i, w = self.bracket(speed_kt)
        if len(self.speeds_kt) == 1:
            return self._A[0].copy(), self._G[0].copy(), self._H[0].copy()
        j = i + 1
        return (
            (1.0 - w) * self._A[i] + w * self._A[j],
            (1.0 - w) * self._G[i] + w * self._G[j],
            (1.0 - w) * self._H[i] + w * self._H[j],
        )

    @property
    def has_feedforward(self) -> bool:
        """True when every design carries a turn feedforward table."""
        return self._ff is not None

    def integrator_rad_s(self, speed_kt: float) -> float:
        """PI corner wi of the integral action at ``speed_kt``, rad/s (0 without integral action)."""
        if not self.integral:
            return 0.0
        i, w = self.bracket(speed_kt)
        if len(self.speeds_kt) == 1:
            return float(self._wi[0])
        return float((1.0 - w) * self._wi[i] + w * self._wi[i + 1])

    def feedforward(self, speed_kt: float, turn_rate_rad_s: float, turn_accel_rad_s2: float = 0.0, rudder_turn=None):
        """Turn feedforward lag inputs ``(sternplane, rudder)``, rad, deviations from trim.

        The steady-turn deflections of the tables at ``|turn_rate_rad_s|`` (linear, held beyond
        the table's last rate; the rudder takes the sign of the turn), interpolated in speed
        like the gains.  The sternplane gets the lead ``delta' / a`` (``a`` the actuator lag,
        ``delta'`` from the reference's turn acceleration) so that its lag output is the
        steady-turn deflection; the rudder gets none: the autopilot previews the reference
        further ahead for it instead (``rudder_turn = (rate, accel)``, the reference at that
        time), which also leads the lag without the lead's wrong-way kick at the start of a
        short turn whose preview already sees its deceleration (``config/shaping.yaml``).
        ``(0.0, 0.0)`` for a schedule without tables.  Plain floats (called every period).
        """
        if self._ff is None:
            return 0.0, 0.0
        i, w = self.bracket(speed_kt)
        ds, dds = self._ff_lookup(i, w, 1, turn_rate_rad_s, turn_accel_rad_s2)
        if rudder_turn is None:
            dr, _ = self._ff_lookup(i, w, 2, turn_rate_rad_s, 0.0)
        else:
            dr, _ = self._ff_lookup(i, w, 2, rudder_turn[0], 0.0)
        return ds + dds / self.lag_rad_s, dr

    def _ff_lookup(self, i, w, col, turn_rate_rad_s, turn_accel_rad_s2):
        """Column ``col`` (1 sternplane, 2 rudder) of the tables at the turn rate, interpolated
        between designs ``i``, ``i + 1`` with weight ``w``: ``(value, d value / dt)``, the value
        signed as the rudder of the turn for ``col = 2``."""
        r = float(turn_rate_rad_s)
        a = -r if r < 0.0 else r
        sgn = 1.0 if r >= 0.0 else -1.0
        da = sgn * float(turn_accel_rad_s2)  # d|r|/dt = sign(r) r'
        v = dv = 0.0
        for j, wj in ((i, 1.0 - w), (i + 1, w)):
            if wj == 0.0 or j >= len(self._ff):
                continue
            rates = self._ff[j][0]
            col_v = self._ff[j][col]
            k = bisect.bisect_right(rates, a) - 1
            if k >= len(rates) - 1:
                v += wj * col_v[-1]
                continue
            slope = (col_v[k + 1] - col_v[k]) / (rates[k + 1] - rates[k])
            v += wj * (col_v[k] + (a - rates[k]) * slope)
            dv += wj * slope * da
        return (sgn * v, sgn * dv) if col == 2 else (v, dv)

    def trim_deflections(self, speed_kt: float) -> np.ndarray:
        """Trim deflections [sternplane, fairwater, rudder] (rad) of the designs, interpolated like A, G, H.

        The compensator works in deviations from trim; the runtime adds these to its output
        (or the plant's own trim, where known).  Zero for records without a trim.
        """
        i, w = self.bracket(speed_kt)
        if len(self.speeds_kt) == 1:
            return self._u0[0].copy()
        return (1.0 - w) * self._u0[i] + w * self._u0[i + 1]

    def __repr__(self):
        return f"GainSchedule(speeds_kt={self.speeds_kt}, integral={self.integral})"


def _trim_u0(design) -> np.ndarray:
    """A design's trim deflections (3,) rad; zero when it has none (or none usable)."""
    t = getattr(design, "trim", None) or {}
    v = np.asarray(t.get("u0", (0.0, 0.0, 0.0)), dtype=float).reshape(-1)
    return v if v.size == 3 and np.all(np.isfinite(v)) else np.zeros(3)
