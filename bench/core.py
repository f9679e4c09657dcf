"""Streaming cost of the core: one 3-axis DoubleIntegrator.step, next to baselines.

Run: .venv/bin/python bench/core.py
Prints microseconds per step and ratios against two baselines measured in the same run:
the floor of calling any compiled (numba) function with the same arguments, and a plain
Python explicit-Euler step on three axes written here (what a naive implementation costs).
Goal (issue 2): <= 5 us per 3-axis step.
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np

from double_integrator_ros.core import DoubleIntegrator, IntegratorParams


@nb.njit(cache=True)
def _floor(buf: np.ndarray, a: np.ndarray, stamp: float) -> int:
    buf[3] = stamp + a[0]
    return 0


def _python_euler(state: list[list[float]], a: list[float], h: float, p: IntegratorParams) -> None:
    e4 = p.epsilon ** 4
    for i in range(3):
        x1, x2, x3 = state[i]
        z = [p.epsilon * x1, p.epsilon ** 2 * x2, x3 - a[i]]
        f = (p.k1 * math.copysign(abs(z[0]) ** p.alpha1, z[0])
             + p.k2 * math.copysign(abs(z[1]) ** p.alpha2, z[1])
             + p.k3 * math.copysign(abs(z[2]) ** p.alpha3, z[2]))
        state[i] = [x1 + h * x2, x2 + h * x3, x3 - h * f / e4]


def best_of(fn, n: int, repeats: int = 5) -> float:
    """Best mean time per call in seconds over ``repeats`` runs of ``n`` calls."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    n = 20000
    h = 1e-3
    t = np.arange(n + 1) * h
    acc = np.stack([np.sin(2 * np.pi * f * t) for f in (0.7, 3.0, 11.0)], axis=1)
    cases = [('implicit alpha3=0.3', IntegratorParams(alpha3=0.3), 'implicit'),
             ('euler    alpha3=0.3', IntegratorParams(alpha3=0.3), 'euler'),
             ('implicit alpha3=1  ', IntegratorParams(alpha3=1.0), 'implicit'),
             ('exact    alpha3=1  ', IntegratorParams(alpha3=1.0), 'exact')]

    buf = np.zeros(40)
    _floor(buf, acc[0], 0.0)

    def run_floor(m: int) -> None:
        for k in range(m):
            _floor(buf, acc[k], t[k])

    p0 = IntegratorParams(alpha3=0.3)

    def run_python(m: int) -> None:
        st = [[0.0, 0.0, 0.0] for _ in range(3)]
        for k in range(m):
            _python_euler(st, acc[k].tolist(), h, p0)

    floor = best_of(run_floor, n)
    naive = best_of(run_python, n)
    print(f'baseline: compiled-call floor      {floor * 1e6:7.2f} us/step')
    print(f'baseline: pure-Python Euler step   {naive * 1e6:7.2f} us/step')
    for name, p, method in cases:
        d = DoubleIntegrator(p, 3, method=method)
        d.step(t[0], acc[0])

        def run(m: int, d: DoubleIntegrator = d) -> None:
            for k in range(1, m + 1):
                d.step(t[k], acc[k])

        cost = best_of(lambda m, run=run, d=d: (d.reset(), run(m)), n)
        print(f'{name}: {cost * 1e6:6.2f} us/step  = {cost / floor:5.2f}x call floor, '
              f'{cost / naive:5.2f}x pure-Python Euler, goal 5 us: '
              f'{"met" if cost <= 5e-6 else "NOT met"}')


if __name__ == '__main__':
    main()
