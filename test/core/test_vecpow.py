"""The implicit solver's power of a row of lanes (core.vecpow): accuracy and both builds."""

from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import numba as nb
import numpy as np
from llvmlite import binding as llvm

from double_integrator_ros.core import IntegratorParams, vecpow

ROOT = Path(__file__).resolve().parents[2]


@nb.njit(cache=False)
def _pow_row(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """pow_rows on a two-row work array holding x and a (x.size a multiple of WIDTH)."""
    S = np.empty((3, x.size))  # noqa: N806
    S[0] = x
    S[1] = a
    vecpow.pow_rows(S, 0, 2, 1, x.size)
    return S[2].copy()


def test_vector_power_is_used_where_it_can_be() -> None:
    """On x86-64 Linux with AVX2 the vector power is active unless switched off."""
    features = llvm.get_host_cpu_features().flatten().split(',')
    if (platform.system() == 'Linux' and platform.machine() == 'x86_64'
            and '+avx2' in features and os.environ.get(vecpow.ENV_SWITCH, '1') != '0'
            and 'NUMBA_CPU_NAME' not in os.environ):
        assert vecpow.VECTOR, vecpow.FALLBACK_REASON
    assert vecpow.padded(1) == vecpow.padded(vecpow.WIDTH) == vecpow.WIDTH
    assert vecpow.padded(vecpow.WIDTH + 1) == 2 * vecpow.WIDTH


def test_power_of_a_row_is_within_one_ulp_of_libm() -> None:
    """Log-uniform bases over the whole double range, the exponents the solver uses."""
    rng = np.random.default_rng(3)
    exps = []
    for a3 in (0.05, 0.1, 0.3, 0.5, 0.9, 0.999):
        p = IntegratorParams.from_R(4.0, alpha3=a3)
        exps += [a3, 1.0 / a3, p.alpha2, p.alpha1]
    n = 4096
    for a in exps:
        x = 10.0 ** rng.uniform(-300, 300, n)
        with np.errstate(over='ignore'):
            ref = x ** a                               # numpy: libm's pow
        ok = np.isfinite(ref) & (ref > 0.0)
        got = _pow_row(x, np.full(n, a))
        ulps = np.abs(got[ok] - ref[ok]) / np.spacing(ref[ok])
        assert ulps.max() <= 1.0, (a, ulps.max())
        assert np.array_equal(np.isinf(got), np.isinf(ref))
    special = np.array([0.0, 5e-324, 1e-310, 1.0, np.inf, np.nan, 2.0, 0.5])
    got = _pow_row(special, np.full(special.size, 0.3))
    ref = special ** 0.3
    assert np.allclose(got, ref, rtol=2e-16, atol=0.0, equal_nan=True)


def test_scalar_build_passes_the_solver_tests() -> None:
    """The fallback build (libm pow, as on ARM or macOS) passes the solver's own tests.

    Run in a subprocess with the switch off (its own numba cache, keyed by the switch):
    the fast root against the bracketed root, grouping bit for bit, streaming against
    batch bit for bit, convergence order and no chattering.
    """
    env = dict(os.environ, **{vecpow.ENV_SWITCH: '0'})
    env.pop('NUMBA_CACHE_DIR', None)
    code = ('import sys, pytest\n'
            'from double_integrator_ros.core import vecpow\n'
            'assert not vecpow.VECTOR, vecpow.FALLBACK_REASON\n'
            'sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", "-k", '
            '"bracketed or streaming_equals_batch or converges_first_order or not_chatter",'
            ' "test/core/test_integrator.py"]))\n')
    res = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    passed = re.search(r'(\d+) passed', res.stdout)
    assert passed and int(passed.group(1)) >= 10 and 'failed' not in res.stdout, res.stdout
