"""Compiled (numba) kernels of the double integrator: one set of equations for every use.

Everything that advances the state lives in this package, once: the streaming object, the
batch function, the sweep and the ROS pipeline all call :func:`advance` or, for the implicit
method, :func:`implicit_lanes` on a group of lanes (the axes of one sample, or several
frequencies; :func:`advance` uses it with one lane), so they produce the same
floating-point numbers for the same input.  No ``fastmath``: results are IEEE
reproducible between the scalar (streaming) and the batched/parallel paths.  The implicit
method takes its powers from :mod:`~double_integrator_ros.core.vecpow` (glibc's vector
``pow`` where available, else libm's): every path of one build gives the same bits, and
the two builds differ in the last bit of a power.

Parameter rows are ``P = [eps, k1, k2, k3, a3, a2, a1]`` (offsets :data:`~..params.PARAM_ROW`,
see ``IntegratorParams.as_row``).

Input hold between two samples ``(t0, a0)`` and ``(t1, a1)`` (dt = t1 - t0):

* ``implicit`` (code 0): backward Euler on substeps of at most ``max_step``; the input at
  the end of each substep is linearly interpolated between a0 and a1 (so with one substep
  it uses a1).
* ``euler`` (code 1): forward Euler on substeps; the input is held at a0 (zero-order
  hold), which is the paper's recursion x[k+1] = x[k] + h f(x[k], a[k]).
* ``exact`` (code 2, linear only): the exact solution for the input held at a0 over the
  whole interval (zero-order hold); no substeps are needed.

Modules (one job each; this ``__init__`` exports their public names):

* :mod:`.substeps` - :func:`substep_count` / :func:`checked_substeps`;
* :mod:`.explicit` - the right-hand side of eq. 1, :func:`euler_substep`, the exact ZOH
  :func:`zoh_matrices` and the layout :data:`EXACT` of their cache;
* :mod:`.implicit` - the grouped backward-Euler solver :func:`implicit_lanes`, its work
  array (:data:`SR`, :func:`work_array`) and stages;
* :mod:`.step` - the step function :func:`advance` / :func:`advance_s`;
* :mod:`.lanes` - the parallel batch :func:`run_lanes` (linear lanes grouped apart:
  :func:`linear_last`);
* :mod:`.stream` - the streaming buffer (:data:`STREAM`) and :func:`stream_step`;
* :mod:`.orbit` - :func:`period_lanes`: one period of a sine with the implicit method, its
  tangent (the monodromy matrix) and the period's Fourier sums (the orbit estimator's
  period map).
"""

from __future__ import annotations

from .explicit import EXACT, EXACT_BLOCK, dx3, euler_substep, spow, zoh_matrices
from .implicit import SR, implicit_lanes, work_array
from .lanes import LANE_GROUP, linear_last, run_lanes
from .orbit import period_lanes
from .step import advance, advance_s
from .stream import STREAM, STREAM_HEADER, StepStatus, stream_step
from .substeps import checked_substeps, substep_count

__all__ = [
    'EXACT', 'EXACT_BLOCK', 'LANE_GROUP', 'SR', 'STREAM', 'STREAM_HEADER', 'StepStatus',
    'advance', 'advance_s', 'checked_substeps', 'dx3', 'euler_substep', 'implicit_lanes',
    'linear_last', 'period_lanes', 'run_lanes', 'spow', 'stream_step', 'substep_count',
    'work_array', 'zoh_matrices',
]
