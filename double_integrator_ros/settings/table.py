"""One parameter-table class for every node: order, defaults, coercion, help, YAML (ROS-free).

A :class:`ParamTable` is an ordered set of :class:`ParamSpec` entries. It gives each user of
a node's parameters the same facts:

* the ROS adapter (:mod:`double_integrator_ros.ros.parameters`) declares every entry with a
  descriptor and re-validates a change as a whole in the on-set callback;
* :meth:`ParamTable.validate` checks a whole mapping (unknown names, types, ranges, choices,
  TF frame ids) and returns the values in their canonical Python types;
* :meth:`ParamTable.usage` is the ``--help`` text and :meth:`ParamTable.render_yaml` the
  commented ``config/<node>.yaml``.

Combinations of parameters (eq. 4, a stable forward Euler step, ...) are checked by the
node's own module (:mod:`.integrator`, :mod:`.sweep`) on top of this.
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..core.errors import ConfigError
from ..msgcodec.cdr import MAX_FRAME_ID_BYTES

#: ROS parameter type names used in the tables (``double[]``: the lengths of
#: :attr:`ParamSpec.lengths`, 3 unless the entry says otherwise).
TYPES = ('double', 'int', 'bool', 'string', 'double[]')

#: Parameters every ROS node has; accepted in YAML files and ignored by validation.
ROS_STANDARD_PARAMS = frozenset({'use_sim_time', 'start_type_description_service'})

#: Longest accepted TF frame id (characters): the IMU messages' limit
#: (:func:`~double_integrator_ros.msgcodec.frame_accepted`); the characters are ASCII, so
#: characters are bytes.
FRAME_ID_MAX_LEN = MAX_FRAME_ID_BYTES
#: The characters of a TF frame id; tf2 also refuses a leading '/' (``validateFrameId``).
FRAME_ID_CHARS = re.compile(r'[A-Za-z0-9_./-]*')
FRAME_ID_RULE = (f'TF frame id: A-Z a-z 0-9 _ . / -, at most {FRAME_ID_MAX_LEN} characters, '
                 "no leading '/'")
#: ``ParamSpec.frame`` values: a frame id that must be set, or one that may be empty.
FRAME_KINDS = ('', 'required', 'optional')


def _short(value: str) -> str:
    """``repr`` of a string, cut to 40 characters (a 1 MB value must not fill a log)."""
    if len(value) <= 40:
        return repr(value)
    return f'{value[:40]!r}... ({len(value)} characters)'


def check_frame_id(name: str, value: str, *, required: bool) -> str:
    """Validate a TF frame id parameter; ``''`` is allowed unless ``required``.

    Raises
    ------
    ConfigError
        Empty (when required), longer than :data:`FRAME_ID_MAX_LEN`, a leading '/', or a
        character outside :data:`FRAME_ID_CHARS`; the message names parameter and value.
    """
    if value == '':
        if required:
            msg = f"{name} must not be empty (a {FRAME_ID_RULE}), got ''"
            raise ConfigError(msg)
        return value
    if len(value) > FRAME_ID_MAX_LEN:
        msg = (f'{name} must be at most {FRAME_ID_MAX_LEN} characters (a TF frame id), '
               f'got {name}={_short(value)}')
        raise ConfigError(msg)
    if value.startswith('/'):
        msg = f"{name} must not start with '/' (tf2 refuses it), got {name}={_short(value)}"
        raise ConfigError(msg)
    if not FRAME_ID_CHARS.fullmatch(value):
        msg = f'{name} must be a {FRAME_ID_RULE}, got {name}={_short(value)}'
        raise ConfigError(msg)
    return value


@dataclass(frozen=True)
class ParamSpec:
    """One entry of a parameter table.

    ``low``/``high`` are inclusive bounds for ROS descriptors (``FloatingPointRange`` or
    ``IntegerRange``); ``open_low``/``open_high`` make the bound strict in
    :meth:`coerce` (ROS ranges are always inclusive, so the callback enforces the strict
    part). ``frame`` marks a TF frame id (:data:`FRAME_KINDS`); ``dynamic_typing`` lets ROS
    accept any type for the entry (the node's module normalises it before validation).
    ``lengths`` are the accepted lengths of a ``double[]``; where 0 is one of them, None
    (what ROS makes of an untyped ``[]`` in a parameter file) is the empty list, and the
    entry needs ``dynamic_typing`` (rclpy types an empty default as a byte array).
    """

    name: str
    type: str
    default: Any
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    group: str = ''
    frame: str = ''
    dynamic_typing: bool = False
    lengths: tuple[int, ...] = (3,)

    def __post_init__(self) -> None:
        """Refuse an entry the table machinery would not understand."""
        if self.type not in TYPES or self.frame not in FRAME_KINDS:
            msg = f'{self.name}: unknown type {self.type!r} or frame kind {self.frame!r}'
            raise ValueError(msg)

    def range_text(self) -> str:
        """Human-readable range, e.g. ``(0, 1)`` or ``one of enu, ned``."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if self.low is None and self.high is None:
            return ''
        lo = '-inf' if self.low is None else f'{self.low:g}'
        hi = 'inf' if self.high is None else f'{self.high:g}'
        left = '(' if self.open_low or self.low is None else '['
        right = ')' if self.open_high or self.high is None else ']'
        return f'{left}{lo}, {hi}{right}'

    def constraints_text(self) -> str:
        """The range, or for a frame id its rule (ROS ``additional_constraints``)."""
        if self.frame:
            return FRAME_ID_RULE + ('' if self.frame == 'required' else '; empty allowed')
        return self.range_text()

    def default_value(self) -> Any:
        """The default in the type ROS declares (a fresh list for arrays)."""
        if self.type == 'double[]':
            return [float(v) for v in self.default]
        if self.type == 'double':
            return float(self.default)
        return self.default

    def coerce(self, value: Any) -> Any:
        """Type-check and range-check one value; return it in its canonical Python type."""
        name = self.name
        if self.type == 'bool':
            if not isinstance(value, bool):
                msg = f'{name} must be a bool, got {value!r}'
                raise ConfigError(msg)
            return value
        if self.type == 'string':
            return self._coerce_string(value)
        if self.type == 'double[]':
            return self._coerce_vector(value)
        # numbers
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            msg = f'{name} must be a number ({self.unit or "dimensionless"}), got {value!r}'
            raise ConfigError(msg)
        if self.type == 'int':
            if int(value) != value:
                msg = f'{name} must be an integer, got {value!r}'
                raise ConfigError(msg)
            out: float = int(value)
        else:
            out = float(value)
            if not math.isfinite(out):
                msg = f'{name} must be finite, got {value!r}'
                raise ConfigError(msg)
        lo, hi = self.low, self.high
        bad_lo = lo is not None and (out <= lo if self.open_low else out < lo)
        bad_hi = hi is not None and (out >= hi if self.open_high else out > hi)
        if bad_lo or bad_hi:
            unit = f' {self.unit}' if self.unit not in ('', '1') else ''
            msg = f'{name} must be in {self.range_text()}{unit}, got {name}={value!r}'
            raise ConfigError(msg)
        return out

    def _coerce_string(self, value: Any) -> str:
        name = self.name
        if not isinstance(value, str):
            msg = f'{name} must be a string, got {value!r}'
            raise ConfigError(msg)
        if self.choices and value not in self.choices:
            msg = f'{name} must be one of {", ".join(self.choices)}, got {value!r}'
            raise ConfigError(msg)
        if self.frame:
            check_frame_id(name, value, required=self.frame == 'required')
        return value

    def _coerce_vector(self, value: Any) -> list[float]:
        what = ('3 numbers (x, y, z in ' if self.lengths == (3,) else
                f'{" or ".join(map(str, self.lengths))} numbers (')
        msg = f'{self.name} must be a list of {what}{self.unit}), got {value!r}'
        if value is None and 0 in self.lengths:
            return []
        try:
            items = [float(v) for v in value]
        except (TypeError, ValueError) as err:
            raise ConfigError(msg) from err
        if any(isinstance(v, bool) for v in value) or len(items) not in self.lengths:
            raise ConfigError(msg)
        if not all(math.isfinite(v) for v in items):
            msg = f'{self.name} must be finite, got {value!r}'
            raise ConfigError(msg)
        return items

    def yaml_value(self, value: Any) -> str:
        """``value`` as it is written in a ROS 2 parameter file."""
        if self.type == 'bool':
            return 'true' if value else 'false'
        if self.type == 'string':
            # plain only where every YAML reader (1.1 and 1.2, rcl's parser) sees a string
            if re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*', value) and value.lower() not in (
                    'true', 'false', 'yes', 'no', 'on', 'off', 'y', 'n', 'null', 'nan',
                    'inf'):
                return value
            return "'" + value.replace("'", "''") + "'"
        if self.type == 'double[]':
            return '[' + ', '.join(repr(float(v)) for v in value) + ']'
        return repr(float(value)) if self.type == 'double' else str(int(value))


class ParamTable:
    """The ordered parameter table of one node.

    Iterating yields the :class:`ParamSpec` entries in declaration (and YAML) order;
    ``table[name]`` is one entry and ``name in table`` asks whether the node has it.

    Parameters
    ----------
    node_name
        The node's default name (the key of its section in the YAML file).
    specs
        The entries, in declaration order.
    header
        Comment lines (without ``'# '``) that open the rendered YAML file.
    group_titles
        Title per :attr:`ParamSpec.group`, written as a ``# === title ===`` line before
        the group's first entry in the YAML file.
    """

    def __init__(self, node_name: str, specs: Sequence[ParamSpec], *,
                 header: Sequence[str] = (), group_titles: Mapping[str, str] | None = None
                 ) -> None:
        self.node_name = node_name
        self.specs: tuple[ParamSpec, ...] = tuple(specs)
        self._by_name = {s.name: s for s in self.specs}
        if len(self._by_name) != len(self.specs):
            msg = f'{node_name}: duplicate parameter names in the table'
            raise ValueError(msg)
        self.header = tuple(header)
        self.group_titles = dict(group_titles or {})

    def __iter__(self) -> Iterator[ParamSpec]:
        """The entries in declaration order."""
        return iter(self.specs)

    def __len__(self) -> int:
        """Number of entries."""
        return len(self.specs)

    def __contains__(self, name: object) -> bool:
        """True if the node has a parameter ``name``."""
        return name in self._by_name

    def __getitem__(self, name: str) -> ParamSpec:
        """The entry ``name``."""
        return self._by_name[name]

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names in declaration order."""
        return tuple(self._by_name)

    def defaults(self) -> dict[str, Any]:
        """Every parameter at its default value (a fresh dict)."""
        return {s.name: s.default_value() if s.type == 'double[]' else s.default
                for s in self.specs}

    def validate(self, values: Mapping[str, Any] | None = None, *,
                 base: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Check a full or partial mapping; every value of the table in its canonical type.

        Missing names come from ``base``, else from the defaults; names in
        :data:`ROS_STANDARD_PARAMS` are ignored.

        Raises
        ------
        ConfigError
            An unknown name, a wrong type, a value out of range or not among the choices,
            an invalid frame id; the message names the parameter and the value.
        """
        merged = self.defaults()
        for source in (base or {}, values or {}):
            merged.update({k: v for k, v in source.items() if k not in ROS_STANDARD_PARAMS})
        unknown = sorted(set(merged) - set(self._by_name))
        if unknown:
            msg = f'unknown parameter {unknown[0]!r} (known: {", ".join(self._by_name)})'
            raise ConfigError(msg)
        return {s.name: s.coerce(merged[s.name]) for s in self.specs}

    def usage(self, head: Sequence[str]) -> str:
        """``--help`` text: the ``head`` lines, then every parameter with unit and default."""
        lines = list(head)
        for spec in self.specs:
            ro = 'read-only' if spec.read_only else ''
            unit = f' [{spec.unit}]' if spec.unit else ''
            note = ', '.join(t for t in (spec.range_text(), ro) if t)
            note = f' ({note})' if note else ''
            lines.append(f'  {spec.name}{unit} = {spec.default!r}{note}: {spec.description}')
        return '\n'.join(lines)

    def render_yaml(self, values: Mapping[str, Any] | None = None, *, width: int = 88) -> str:
        """The commented ROS 2 parameter file of the node.

        Each parameter gets a comment with its meaning, type, unit, range and default; the
        values are the defaults unless ``values`` overrides some (validated).
        """
        vals = self.validate(values)
        lines = [f'# {text}' for text in self.header]
        lines += [f'{self.node_name}:', '  ros__parameters:']
        group = None
        for spec in self.specs:
            if spec.group != group:
                group = spec.group
                if group in self.group_titles:
                    lines.append('')
                    lines.append(f'    # === {self.group_titles[group]} ===')
            rng = spec.range_text()
            meta = f'[{spec.type}' + (f'; {spec.unit}' if spec.unit not in ('', '1') else '')
            meta += f'; {rng}' if rng else ''
            meta += f'; default {spec.yaml_value(spec.default)}'
            meta += '; read-only: set at start]' if spec.read_only else ']'
            for text in textwrap.wrap(f'{spec.description} {meta}', width=width,
                                      break_on_hyphens=False):
                lines.append(f'    # {text}')
            lines.append(f'    {spec.name}: {spec.yaml_value(vals[spec.name])}')
        return '\n'.join(lines) + '\n'
