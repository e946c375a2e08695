"""``numpy.linalg.solve`` and ``inv`` for the controller's small float systems, a frame's
several calls: the very LAPACK routines ``numpy.linalg`` calls (its ``_umath_linalg``
gufuncs), with the same ``LinAlgError`` for a singular matrix, without the wrapper's argument
conversions and checks, which cost several times the solve of a 6x6 system. The results are
numpy's, bit for bit (``tests/control/test_linalg.py``). The arguments are those of every
call site: square float matrices, and right-hand sides of matching size; nothing is checked
(an array-like is converted to float by the gufunc itself).

numpy.linalg raises for a singular matrix through its floating-point error state: around
each gufunc it enters ``np.errstate(call=..., invalid="call")``, and the gufunc's "invalid"
flag calls the function that raises. Building that state is most of a ``np.errstate``'s cost
(3.5 us, as much as the solve), so it is built once here and set and reset around each call
(numpy's own context variable; ``np.errstate`` where a numpy lacks it). The error state
outside a call is never changed."""

import numpy as np

try:  # numpy's own module since 1.8; if a numpy moves it, numpy.linalg serves
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - no numpy here lacks it
    _umath_linalg = None


def _singular(error, flag):
    raise np.linalg.LinAlgError("Singular matrix")


_STATE = dict(call=_singular, invalid="call", over="ignore", divide="ignore", under="ignore")

try:  # numpy >= 2: the error state is one context variable, and np.errstate sets it
    from numpy._core._ufunc_config import _extobj_contextvar, _make_extobj
    _EXTOBJ = _make_extobj(**_STATE)
except ImportError:  # pragma: no cover - numpy 1.x
    _extobj_contextvar = None


def _call(gufunc, *args):
    """``gufunc(*args)`` on float64 under numpy.linalg's error state."""
    if _extobj_contextvar is None:  # pragma: no cover
        with np.errstate(**_STATE):
            return gufunc(*args, signature=("dd->d" if len(args) == 2 else "d->d"))
    token = _extobj_contextvar.set(_EXTOBJ)
    try:
        return gufunc(*args, signature=("dd->d" if len(args) == 2 else "d->d"))
    finally:
        _extobj_contextvar.reset(token)


def solve(a, b):
    """``numpy.linalg.solve(a, b)`` for ``a`` (n, n) and ``b`` (n,) or (n, k), float arrays."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.solve(a, b)
    return _call(_umath_linalg.solve1 if np.ndim(b) == 1 else _umath_linalg.solve, a, b)


def inv(a):
    """``numpy.linalg.inv(a)`` for ``a`` (n, n), a float array."""
    if _umath_linalg is None:  # pragma: no cover
        return np.linalg.inv(a)
    return _call(_umath_linalg.inv, a)
