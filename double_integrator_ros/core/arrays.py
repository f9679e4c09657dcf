"""Validation of array arguments at the core's public entry points (numpy only)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .errors import InputError

FloatArray = npt.NDArray[np.float64]


def as_vectors(name: str, arr: npt.ArrayLike, n: int | None = None, *,
               finite: bool = False) -> FloatArray:
    """``arr`` as a C-contiguous float64 ``(n, 3)`` array, or an InputError naming ``name``.

    ``n = None`` accepts any number of rows; ``finite`` also refuses NaN and infinities.
    """
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if out.ndim != 2 or out.shape[1] != 3 or (n is not None and out.shape[0] != n):
        want = f'({n}, 3)' if n is not None else '(N, 3)'
        msg = f'{name} must have shape {want}, got {out.shape}'
        raise InputError(msg)
    if finite and not np.all(np.isfinite(out)):
        row = int(np.argwhere(~np.isfinite(out))[0, 0])
        msg = f'{name} must be finite, got a non-finite value in row {row}'
        raise InputError(msg)
    return out
