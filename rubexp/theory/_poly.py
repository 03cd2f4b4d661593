"""Polynomials in the whirl speed and the bands where a set of them is positive.

The steady full-rub quantities are rational in the whirl speed ``w`` (rad/s), so the edges of
"N > 0", "|D_r| < |D_s|" and "|T/N| <= mu" are roots of real polynomials. Finding them as roots
is exact and needs no grid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.polynomial import polynomial as P

__all__ = ["Band", "positive_bands", "real_positive_roots"]

#: A band ``(low, high)``; ``high`` is None when the band is unbounded above.
Band = tuple[float, float | None]


def real_positive_roots(coeffs: np.ndarray) -> np.ndarray:
    """Real roots ``x > 0`` of a real polynomial (ascending coefficients), polished, sorted."""
    c = np.trim_zeros(np.asarray(coeffs, dtype=float), "b")
    if c.size < 2:
        return np.empty(0)
    scale = np.max(np.abs(c))
    c = c / scale
    roots = P.polyroots(c)
    keep = np.abs(roots.imag) <= 1e-7 * np.maximum(np.abs(roots), 1.0)
    x = roots.real[keep & (roots.real > 0)]
    dc = P.polyder(c)
    for _ in range(3):  # Newton polish of near-real roots
        d = P.polyval(x, dc)
        step = np.divide(P.polyval(x, c), d, out=np.zeros_like(x), where=d != 0)
        x = x - step
    return np.unique(x[x > 0])


def positive_bands(polys: Sequence[np.ndarray]) -> list[Band]:
    """Bands of ``x >= 0`` where every polynomial in ``polys`` is positive.

    Parameters
    ----------
    polys : sequence of ndarray
        Real polynomials in ``x`` (ascending coefficients).

    Returns
    -------
    list of (low, high)
        Sorted, merged bands; ``high`` is None when the band extends to infinity.
    """
    edges = np.unique(np.concatenate([[0.0], *[real_positive_roots(p) for p in polys]]))
    # test points: midpoints between consecutive edges, and one beyond the last edge
    tail = edges[-1] * 2.0 + 1.0
    mids = np.concatenate([(edges[:-1] + edges[1:]) / 2, [tail]])
    ok = np.ones(mids.size, dtype=bool)
    for p in polys:
        c = np.asarray(p, dtype=float)
        ok &= P.polyval(mids, c) > 0
    bands: list[Band] = []
    highs = [float(e) for e in edges[1:]] + [math.inf]
    for lo, hi, good in zip(edges, highs, ok, strict=True):
        if not good:
            continue
        if bands and bands[-1][1] == lo:
            bands[-1] = (bands[-1][0], hi)
        else:
            bands.append((float(lo), hi))
    return [(lo, None if hi is None or math.isinf(hi) else hi) for lo, hi in bands]
