"""CI-sized live-node attack (issue 14): ``bench/fuzz_node.py`` against the node subprocess.

Malformed typed and raw CDR, huge strings, NaN/Inf, bad stamps, absurd accelerations, bad
quaternions and parameter attacks; then the node must be alive, answer a parameter get and
a reset, publish finite outputs for a clean burst, keep its memory, and stop on SIGTERM.
The long campaign is ``python bench/fuzz_node.py``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

SCRIPT = Path(__file__).resolve().parents[2] / 'bench' / 'fuzz_node.py'
CASES = 1200          # per path: ~15 s of attack, 60 parameter attacks (the list cycles)
BOUND_S = 10.0        # the node must answer a parameter get / a reset within this
MAX_RSS_GROWTH_MB = 64.0


def _fuzz_module():
    spec = importlib.util.spec_from_file_location('fuzz_node', SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules['fuzz_node'] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize('fast', [True, False], ids=['fast', 'plain'])
def test_node_survives_attack_campaign(ros_env, tmp_path, fast):
    fuzz = _fuzz_module()
    report = fuzz.run_campaign(CASES, fast, seed=7, env=ros_env, log_dir=tmp_path,
                               huge=65536, bound_s=BOUND_S, check_every=300)
    print('\n'.join(report.lines()))
    summary = '\n'.join(report.lines())
    assert set(report.cases) == {'good', 'typed', 'stamp', 'raw', 'param'}, summary
    assert not report.crashed and not report.hangs, summary
    assert report.tracebacks == 0 and report.internal_error_lines == 0, summary
    assert report.diag.get('internal errors') == '0', summary
    # malformed CDR is counted on both paths (issue 14.7)
    assert int(report.diag.get('undecodable messages', '0')) > 0, summary
    assert report.cases['param'] >= len(fuzz.REFUSE) + len(fuzz.ACCEPT), summary  # all sent
    assert report.param_timeouts == 0, summary
    assert not report.wrongly_accepted and not report.wrongly_refused, summary
    assert report.get_param_s is not None and report.reset_s is not None, summary
    assert report.burst_answered >= 0.95 * report.burst_sent and report.burst_finite, summary
    assert report.rss_growth_mb < MAX_RSS_GROWTH_MB, summary
    assert report.sigterm_exit == 0, summary
