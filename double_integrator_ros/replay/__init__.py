"""Offline replay of a bag through the live node's pipeline, with outputs and evaluation.

``replay_bag(bag, out, config, options) -> ReplayReport`` is the typed entry point (the
``replay`` command maps its flags onto it).  One module per job:

* :mod:`.inputs` - the IMU topic and ground truth of the bag;
* :mod:`.run` - every sample through :class:`~core.estimation.pipeline.ImuPipeline`;
* :mod:`.outputs` - the node's four output topics (as it publishes them) and ``estimates.csv``;
* :mod:`.evaluation` - samples to evaluate, baselines, grid, metrics, the printed table;
* :mod:`.trajectory` - alignment to the truth frame, ATE / RPE, the TUM files;
* :mod:`.output_dir` - the output built aside and installed in one rename; partial
  directories of killed runs removed;
* :mod:`.report` - :class:`ReplayReport` and ``metrics.json``; :mod:`.api` - ``replay_bag``.

May import ``core``, ``bag``, ``msgcodec``, ``settings`` and ``plots``; never ``ros`` or ``cli``.
"""

from .api import ReplayOptions, replay_bag
from .evaluation import (
    DEFAULT_GRID_ALPHA3,
    DEFAULT_GRID_EPSILON,
    EvaluationOptions,
    GridSpec,
    ReplayEvaluation,
    SampleSelection,
)
from .outputs import TOPIC_ACCELERATION, TOPIC_ODOMETRY, TOPIC_POSITION, TOPIC_VELOCITY
from .report import ReplayReport
from .trajectory import TrajectoryEvaluation, TrajectoryOptions

__all__ = ['DEFAULT_GRID_ALPHA3', 'DEFAULT_GRID_EPSILON', 'TOPIC_ACCELERATION', 'TOPIC_ODOMETRY',
           'TOPIC_POSITION', 'TOPIC_VELOCITY', 'EvaluationOptions', 'GridSpec',
           'ReplayEvaluation', 'ReplayOptions', 'ReplayReport', 'SampleSelection',
           'TrajectoryEvaluation', 'TrajectoryOptions', 'replay_bag']
