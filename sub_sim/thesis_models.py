"""The thesis's linear models at 5, 10 and 20 kt with the OCR corrections applied.

Each correction names the entry (1-based, Table 2.1 order), the printed value
and the corrected value; :func:`_apply` asserts that the printed value is the
one in :mod:`sub_sim.thesis_tables` before replacing it.  The evidence for
each edit is in ``shared/thesis/OCR-CORRECTIONS.md`` (eigenvalue and zero
matching, u0 / u0**2 speed scaling, the FORTRAN E-format glyph rule).

The 10 and 5 kt tables give only the sternplane and rudder columns; their
fairwater column is the 20 kt column scaled by (u0 / 33.33)**2 (the G&H
scaling that the other control columns obey), and is marked as inferred.
"""

from __future__ import annotations

import functools

import numpy as np

from . import thesis_tables as T
from .linear_model import LinearModel

__all__ = ["CORRECTIONS", "thesis_model", "thesis_models", "THESIS_SPEEDS_KT", "THESIS_U0_FPS"]

THESIS_SPEEDS_KT = (5.0, 10.0, 20.0)
#: Trim forward speeds read from the z-dot / theta entry of each table, ft/s.
THESIS_U0_FPS = {20.0: 33.3301, 10.0: 16.7, 5.0: 8.81}
#: Trim roll angle phi0 implied by the sin(phi0) kinematic entries, rad.
THESIS_PHI0 = {20.0: 1.0626e-4, 10.0: -3.08e-4, 5.0: -1.94e-4}

# (table, row, col, printed, corrected, kind)  rows/cols 1-based.
CORRECTIONS = {
    20.0: [
        ("A", 2, 2, -0.09121e-01, -0.89121e-01, "digit 0->8"),
        ("A", 2, 4, -0.09461e00, -0.89461e00, "digit 0->8"),
        ("A", 6, 2, -0.14551e-02, -0.16551e-02, "digit 4->6"),
        ("A", 3, 3, -0.50040e-01, -0.58040e-01, "digit 0->8"),
        ("A", 3, 5, 0.07214e01, 0.87214e01, "digit 0->8"),
        ("A", 5, 8, -0.23122e-02, -0.25122e-02, "digit 3->5"),
    ],
    10.0: [
        ("A", 4, 4, -0.180, -0.150, "digit 8->5"),
        ("A", 2, 2, -0.481e-01, -0.451e-01, "digit 8->5"),
        ("A", 2, 6, -0.801e01, -5.79, "fit"),
        ("A", 5, 8, -0.231e-02, -0.251e-02, "digit 3->5"),
        ("A", 5, 5, -0.133, -0.135, "digit 3->5"),
        ("A", 5, 11, -0.540e-02, -0.570e-02, "fit"),
    ],
    5.0: [
        ("A", 5, 5, -0.787e-01, -0.707e-01, "digit 8->0"),
        ("A", 5, 3, 0.269e-05, 0.269e-03, "exponent"),
        ("A", 6, 2, -0.632e-03, -0.432e-03, "digit 6->4"),
        ("A", 3, 1, -0.180e-04, -0.180e-06, "exponent"),
    ],
}


def _apply(matrix: np.ndarray, speed: float) -> np.ndarray:
    out = np.array(matrix, dtype=float)
    for _, row, col, printed, corrected, _kind in CORRECTIONS[speed]:
        seen = out[row - 1, col - 1]
        if not np.isclose(seen, printed, rtol=1e-9, atol=0.0):
            raise AssertionError(f"{speed} kt A({row},{col}): expected printed {printed}, found {seen}")
        out[row - 1, col - 1] = corrected
    return out


@functools.lru_cache(maxsize=None)
def _build(speed: float) -> LinearModel:
    u0 = THESIS_U0_FPS[speed]
    x0 = np.zeros(10)
    x0[0] = u0
    x0[6] = THESIS_PHI0[speed]
    B20 = np.array(T.B20_PRINTED, dtype=float)
    if speed == 20.0:
        A = _apply(T.A20_PRINTED, speed)
        B = B20
        src = "Milliken 1984 Table C.2, 6 OCR corrections (OCR-CORRECTIONS.md)"
    else:
        aug = _apply(T.A10_AUG_PRINTED if speed == 10.0 else T.A5_AUG_PRINTED, speed)
        A = aug[:10, :10]
        B = np.zeros((10, 3))
        B[:, 0] = aug[:10, 10]
        B[:, 2] = aug[:10, 11]
        B[:, 1] = B20[:, 1] * (u0 / THESIS_U0_FPS[20.0]) ** 2
        table = "D.1" if speed == 10.0 else "E.1"
        src = (
            f"Milliken 1984 Table {table}, {len(CORRECTIONS[speed])} OCR corrections "
            "(OCR-CORRECTIONS.md); fairwater column inferred from Table C.2 by u0^2 scaling"
        )
    return LinearModel(speed_kt=speed, A=A, B=B, x0=x0, source=src)


def thesis_model(speed_kt: float) -> LinearModel:
    """The corrected thesis linear model at 5, 10 or 20 kt (a fresh copy)."""
    speed = float(speed_kt)
    if speed not in THESIS_U0_FPS:
        raise ValueError(f"the thesis has linear models at {THESIS_SPEEDS_KT} kt only, not {speed_kt!r}")
    m = _build(speed)
    return LinearModel(speed_kt=m.speed_kt, A=m.A.copy(), B=m.B.copy(), x0=m.x0.copy(), u0=m.u0.copy(), source=m.source)


def thesis_models() -> dict:
    """All three corrected thesis models keyed by speed in knots."""
    return {s: thesis_model(s) for s in THESIS_SPEEDS_KT}
