"""ROS 2 parameter files and command-line values, read as YAML 1.2 (ruamel.yaml).

A node reads ``-p epsilon:=2e-1`` and ``epsilon: 2e-1`` in a ``--params-file`` as a double
(rcl's parameter parser converts numbers with ``strtod``); YAML 1.2 agrees (``2e-1``,
``1E3``, ``.5`` are floats), while a YAML 1.1 reader such as PyYAML returns the first two as
strings. ruamel.yaml is the package's one YAML library; it is imported on first use, so the
live node does not need it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError
from .integrator import NODE_NAME

#: Longest parameter file read (bytes). It is parsed whole by a pure-Python YAML loader
#: (about 1 s per MB); a node's parameters are a few kilobytes.
MAX_PARAMS_FILE_BYTES = 1 << 20


def _load(text: str) -> Any:
    """``text`` parsed as one YAML 1.2 document (plain dicts, lists and scalars)."""
    from ruamel.yaml import YAML

    return YAML(typ='safe', pure=True).load(text)


def _yaml_error() -> type[Exception]:
    from ruamel.yaml import YAMLError

    return YAMLError


def parse_value(text: str) -> Any:
    """A parameter value given as text (``--param NAME=VALUE``), read as YAML 1.2.

    ``'2e-1'`` -> 0.2, ``'1E3'`` -> 1000.0, ``'.5'`` -> 0.5, ``'-3'`` -> -3, ``'true'`` ->
    True, ``"'abc'"`` -> ``'abc'``, ``'[1, 2, 3]'`` -> a list. Empty text is the empty
    string; text that is not valid YAML is returned as it is (a string).
    """
    if not text.strip():
        return ''
    try:
        return _load(text)
    except _yaml_error():
        return text


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            _flatten(name + '.', value, out)
        else:
            out[name] = value


def _node_keys(node_name: str) -> tuple[str, ...]:
    bare = node_name.strip('/')
    return ('/**', f'/**/{bare}', bare, f'/{bare}')


def load_params_yaml(path: str | Path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """Read the parameters of ``node_name`` from a ROS 2 parameter YAML file.

    Accepts the ``ros2 run ... --ros-args --params-file`` format: top-level keys
    ``/**`` (every node), ``/**/<node>``, ``/<namespace>/<node>``, ``<node>`` or ``/<node>``,
    each holding a ``ros__parameters`` mapping (nested mappings become dotted names).
    More specific keys win over ``/**``. The values are returned unvalidated; pass them to
    :func:`~.integrator.validate`.

    Raises
    ------
    ConfigError
        The file is missing, is over :data:`MAX_PARAMS_FILE_BYTES`, is not YAML, or has no
        ``ros__parameters`` for the node.
    """
    p = Path(path)
    try:
        with p.open('rb') as f:
            # one byte more than the bound tells a file over it without reading it all
            raw = f.read(MAX_PARAMS_FILE_BYTES + 1)
            if len(raw) > MAX_PARAMS_FILE_BYTES:
                size = max(os.fstat(f.fileno()).st_size, len(raw))   # a pipe: 0
                msg = (f'parameter file {str(p)!r} is {size} bytes, more than the '
                       f'{MAX_PARAMS_FILE_BYTES} bytes read (a node\'s parameters are '
                       'kilobytes)')
                raise ConfigError(msg)
        text = raw.decode('utf-8')
    except (OSError, UnicodeDecodeError) as err:
        msg = f'cannot read parameter file {str(p)!r}: {err}'
        raise ConfigError(msg) from err
    try:
        doc = _load(text)
    except _yaml_error() as err:
        msg = f'parameter file {str(p)!r} is not valid YAML: {err}'
        raise ConfigError(msg) from err
    if not isinstance(doc, Mapping):
        msg = f'parameter file {str(p)!r} must map node names to ros__parameters, got {doc!r}'
        raise ConfigError(msg)
    out: dict[str, Any] = {}
    found = False
    bare = node_name.strip('/')
    # generic first, then namespaced (/ns/<node>), then the exact node keys
    keys = [k for k in _node_keys(node_name)[:2] if k in doc]
    keys += [k for k in doc if isinstance(k, str) and k.startswith('/') and k.endswith(
        '/' + bare) and k not in _node_keys(node_name)]
    keys += [k for k in _node_keys(node_name)[2:] if k in doc]
    for key in keys:
        section = doc.get(key)
        if section is None:
            continue
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            msg = (f'parameter file {str(p)!r}: section {key!r} must contain '
                   f'ros__parameters, got {section!r}')
            raise ConfigError(msg)
        rp = section['ros__parameters'] or {}
        if not isinstance(rp, Mapping):
            msg = f'parameter file {str(p)!r}: {key}.ros__parameters must be a mapping'
            raise ConfigError(msg)
        _flatten('', rp, out)
        found = True
    if not found:
        msg = (f'parameter file {str(p)!r} has no ros__parameters for node {node_name!r} '
               f'(looked for keys {", ".join(_node_keys(node_name))}; found {list(doc)})')
        raise ConfigError(msg)
    return out
