"""The stability test functions of one orbit (its signature) and the event that takes one
signature to another."""

from __future__ import annotations

import numpy as np

COMPLEX_TOL = 1e-6  # |Im mu| / |mu| below this: a real multiplier (eigvals of a real 8 x 8 matrix)


Signature = tuple[int, int, int, int, int, int]


def signature(multipliers: np.ndarray) -> Signature:
    """What the stability test functions say at one orbit: (the count of multipliers outside
    the unit circle, sign det(J - I), sign det(J + I), and of those outside: the complex
    ones, the real positive, the real negative). det(J -+ I) = prod(mu -+ 1) is real and
    changes sign exactly when an odd number of real multipliers passes +1 (fold, branch
    point) or -1 (period doubling); a complex pair never changes it (|mu -+ 1|^2 > 0). The
    last three say which kind of multiplier is outside, so that a pair going in while a
    real one goes out (the count 2 -> 1) is not taken for one period doubling."""
    mu = np.asarray(multipliers, dtype=complex)
    plus, minus = float(np.prod(mu - 1.0).real), float(np.prod(mu + 1.0).real)
    out = mu[np.abs(mu) > 1.0]
    real = np.abs(out.imag) <= COMPLEX_TOL * np.abs(out)
    return (len(out), 1 if plus >= 0 else -1, 1 if minus >= 0 else -1, int((~real).sum()),
            int((real & (out.real > 0)).sum()), int((real & (out.real < 0)).sum()))


def crossing(left: Signature, right: Signature) -> str | None:
    """The one event that takes signature `left` to `right`: "" none, "plus" a real multiplier
    through +1 (fold or branch point: the count and the real positive ones outside change by
    1, det(J - I) its sign), "minus" through -1 (period doubling: by 1, det(J + I)), "double"
    two at once with neither determinant changing (a complex pair, Neimark-Sacker, or a real
    double multiplier of the planets' symmetry: by 2); None where no single event explains it
    (two events in one step, or multipliers colliding outside the circle: refined)."""
    if left == right:
        return ""
    dn = abs(right[0] - left[0])
    dp, dm = left[1] != right[1], left[2] != right[2]
    dc, dpos, dneg = (abs(right[i] - left[i]) for i in (3, 4, 5))
    if dn == 1 and dp and not dm and (dc, dpos, dneg) == (0, 1, 0):
        return "plus"
    if dn == 1 and dm and not dp and (dc, dpos, dneg) == (0, 0, 1):
        return "minus"
    if dn == 2 and not dp and not dm and sorted((dc, dpos, dneg)) == [0, 0, 2]:
        return "double"
    return None


def _stability_changed(a: Signature, b: Signature) -> bool:
    """A multiplier crossed the unit circle between a and b (not merely two colliding outside)."""
    return a[:3] != b[:3]
