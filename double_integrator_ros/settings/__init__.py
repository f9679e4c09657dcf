"""The parameter tables of the nodes and what they build (ROS-free).

* :mod:`.table`: :class:`ParamSpec` and :class:`ParamTable`, the one table machinery
  (defaults, coercion, frame ids, ``--help`` text, commented YAML);
* :mod:`.integrator`: the table of ``integrator_node`` and :func:`validate`, which builds
  the core's :class:`~core.estimation.config.PipelineConfig` and the node-only
  settings (:class:`IntegratorSettings`);
* :mod:`.aiding`: the table's aided-navigation entries and :class:`AidingSettings` (topics,
  source parameters, the observer's config, ``converters()``);
* :mod:`.sweep`: the table of ``sweep_node`` and :func:`validate_sweep`;
* :mod:`.yamlio`: ROS 2 parameter files and command-line values as YAML 1.2.

``python -m double_integrator_ros.settings [--node NAME] [PATH]`` prints (or writes) the
commented parameter file of a node (``config/integrator.yaml``, ``config/sweep.yaml``).
"""

from __future__ import annotations

from .aiding import AIDING_SPECS, AidingSettings, AidingTopics
from .integrator import (
    INTEGRATOR_PARAMS,
    NODE_DEFAULTS,
    NODE_NAME,
    IntegratorSettings,
    validate,
)
from .sweep import SWEEP_NODE_NAME, SWEEP_PARAMS, validate_sweep
from .table import (
    FRAME_ID_MAX_LEN,
    ROS_STANDARD_PARAMS,
    TYPES,
    ParamSpec,
    ParamTable,
    check_frame_id,
)
from .yamlio import load_params_yaml, parse_value

#: Every node's table by node name.
TABLES: dict[str, ParamTable] = {t.node_name: t for t in (INTEGRATOR_PARAMS, SWEEP_PARAMS)}

__all__ = ['AIDING_SPECS', 'FRAME_ID_MAX_LEN', 'INTEGRATOR_PARAMS', 'NODE_DEFAULTS', 'NODE_NAME',
           'AidingSettings', 'AidingTopics',
           'ROS_STANDARD_PARAMS', 'SWEEP_NODE_NAME', 'SWEEP_PARAMS', 'TABLES', 'TYPES',
           'IntegratorSettings', 'ParamSpec', 'ParamTable', 'check_frame_id',
           'load_params_yaml', 'parse_value', 'validate', 'validate_sweep']
