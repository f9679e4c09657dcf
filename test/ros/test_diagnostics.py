"""Level and text of the node's diagnostics (IMU and aided) from one period's counts."""

from __future__ import annotations

import pytest

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticStatus as DS  # noqa: E402

from double_integrator_ros.core.estimation.pipeline import ImuPipeline  # noqa: E402
from double_integrator_ros.ros.diagnostics import (  # noqa: E402
    AidedWindow,
    Window,
    aided_level_and_text,
    level_and_text,
)

ZERO = dict.fromkeys(ImuPipeline().counters(), 0)


REFUSAL = ('refused: not still (residual std on some axis 0.566 m/s^2 > bias_max_std '
           '0.5 m/s^2)')


def _w(received=0, undecodable=0, internal=0, lost=0, refusal=None, **counts):
    return Window(1.0, received, ZERO | counts, undecodable, internal, lost, refusal)


@pytest.mark.parametrize(('window', 'level', 'text'), [
    (_w(), DS.WARN, 'no IMU messages'),
    (_w(10, accepted=10, ok=10), DS.OK, 'integrating'),
    (_w(0, undecodable=20), DS.ERROR, 'every IMU message rejected in the last 1 s: '
                                      '20 undecodable'),
    (_w(5, accepted=0, reject_no_orientation=5), DS.ERROR,
     'every IMU message rejected in the last 1 s: 5 no orientation (orientation_source=message)'),
    (_w(10, 2, accepted=7, reject_nonfinite=2, reject_stamp=1), DS.WARN,
     '5 messages rejected in the last 1 s: 2 undecodable, 1 bad stamp, 2 non-finite'),
    (_w(10, accepted=10, still=10), DS.OK, 'integrating'),   # still samples: zero-velocity updates
    (_w(10, accepted=10, gap_restarts=1), DS.WARN, '1 automatic restarts in the last 1 s'),
    (_w(10, lost=3, accepted=10), DS.WARN, '3 messages lost in the middleware in the last 1 s'),
    (_w(10, accepted=10, bias_refused=1, refusal=REFUSAL), DS.WARN,
     '1 bias estimates refused in the last 1 s, the previous one stays in use: ' + REFUSAL),
    (_w(10, accepted=10, refusal=REFUSAL), DS.OK, 'integrating'),  # an older refusal
    (_w(10, accepted=10, internal=1, bias_refused=1, refusal=REFUSAL), DS.ERROR,
     '1 internal errors in the last 1 s (see the log)'),
    (_w(10, internal=1, accepted=9, reject_absurd=1), DS.ERROR,
     '1 internal errors in the last 1 s (see the log)'),
])
def test_level_and_text_follow_the_window(window, level, text):
    assert level_and_text(window) == (level, text)


@pytest.mark.parametrize(('window', 'level', 'text'), [
    (AidedWindow(1.0), DS.OK, 'aided'),
    (AidedWindow(1.0, started=False), DS.WARN, 'no IMU estimate yet'),
    (AidedWindow(1.0, aligned=False, valid=False, heading_speed_mps=3.0), DS.WARN,
     'not aligned: no heading yet (aligned to the GNSS course once faster than heading_speed '
     '3 m/s)'),
    (AidedWindow(1.0, valid=False, no_reference_s=4.5, position_sigma_m=12.25), DS.WARN,
     'aided estimate not valid (no reference for 4.5 s, position sigma 12.2 m)'),
    (AidedWindow(1.0, valid=False, position_source=False, position_sigma_m=3.0), DS.WARN,
     'aided estimate not valid (no horizontal position reference configured, position '
     'sigma 3 m)'),
    (AidedWindow(1.0, refused=((2, 'gnss', 'no fix'), (1, 'baro', 'undecodable'))), DS.WARN,
     '3 aiding messages refused in the last 1 s: 2 gnss no fix, 1 baro undecodable'),
    (AidedWindow(1.0, valid=False, refused=((2, 'gnss', 'no fix'),), no_reference_s=2.0,
                 position_sigma_m=11.0), DS.WARN,
     'aided estimate not valid (no reference for 2 s, position sigma 11 m)'),
    (AidedWindow(1.0, gated=((3, 'gnss'),), late=((1, 'baro'),)), DS.WARN,
     '4 reference rows not fused in the last 1 s: 3 gnss rejected by the gate, 1 baro late'),
])
def test_aided_level_and_text(window, level, text):
    assert aided_level_and_text(window) == (level, text)
