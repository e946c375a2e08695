"""``numpy.linalg.solve`` and ``inv`` for the controller's small float systems, a frame's
several calls: the very LAPACK routines ``numpy.linalg`` calls (its ``_umath_linalg``
gufuncs), with the same ``LinAlgError`` for a singular matrix, without the wrapper's argument
conversions and checks, which cost several times the solve of a 6x6 system. The results are
numpy's, bit for bit (``tests/control/test_linalg.py``). The arguments are those of every
call site: square float matrices, and right-hand sides of matching size; nothing is checked
(an array-like is converted to float by the gufunc itself)."""

import numpy as np

try:  # numpy's own module since 1.8; if a numpy moves it, numpy.linalg serves
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - no numpy here lacks it
    _umath_linalg = None


def _singular(error, flag):
    raise np.linalg.LinAlgError("Singular matrix")


def _errors():
    # numpy.linalg's own error state around its gufuncs: a singular matrix raises.
    return np.errstate(call=_singular, invalid="call", over="ignore", divide="ignore",
                       under="ignore")


def solve(a, b):
    """``numpy.linalg.solve(a, b)`` for ``a`` (n, n) and ``b`` (n,) or (n, k), float arrays."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    gufunc = _umath_linalg.solve1 if np.ndim(b) == 1 else _umath_linalg.solve
    with _errors():
        return gufunc(a, b, signature="dd->d")


def inv(a):
    """``numpy.linalg.inv(a)`` for ``a`` (n, n), a float array."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.inv(a)
    with _errors():
        return _umath_linalg.inv(a, signature="d->d")
