"""replay with references: the aiding topics of a bag, simulated GNSS, outages (end to end).

The comma2k19 drive (real u-blox fixes and velocity, a phone IMU without orientation) is
the shared bag (skipped where ../shared is absent); the shipped quadrotor flight has an
RTK truth only, so its fixes are simulated.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from double_integrator_ros.cli import replay as R

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / 'shared' / 'bags'
if not SHARED.is_dir():
    SHARED = REPO.parents[1] / 'shared' / 'bags'
CAR = SHARED / 'comma2k19' / 'highway_280_seg40'
FLIGHT = REPO / 'bags' / 'ansfl_quadrotor' / 'horizontal_path11'
CAR_PARAMS = ['--param', 'gnss_topic=/gnss/fix', '--param', 'gnss_velocity_topic=/gnss/vel',
              '--param', 'aiding_time_constant_h=1', '--param', 'aiding_time_constant_v=1',
              '--param', 'aiding_bias_time_constant=1']


def _replay(tmp_path: Path, bag: Path, *extra: str) -> dict:
    out = tmp_path / 'out'
    assert R.main([str(bag), '--out', str(out), '--no-plots', '--no-progress', *extra]) == 0
    return json.loads((out / 'metrics.json').read_text())


@pytest.mark.skipif(not CAR.is_dir(), reason='shared comma2k19 bag not available')
def test_car_drive_aided_by_its_gnss(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    m = _replay(tmp_path, CAR, *CAR_PARAMS)
    a = m['aiding']
    assert a['rows'] == {'gnss': 579, 'gnss_velocity': 579}
    assert a['datum'] is not None                      # the bag's: estimate and truth share it
    assert a['zero_velocity_updates'] == 0 and a['still_vetoed'] > 1000   # a cruise is no rest
    assert a['aligned_fraction'] > 0.9                  # heading from the course over ground
    node = m['evaluation']['rows'][0]
    assert node['name'].startswith('node')
    csv = (tmp_path / 'out' / 'estimates.csv').read_text().splitlines()
    assert 'aided_valid' in csv[0] and len(csv) == 6249
    assert 'aided: rows' in capsys.readouterr().out


@pytest.mark.skipif(not CAR.is_dir(), reason='shared comma2k19 bag not available')
def test_outages_rows_in_metrics(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    m = _replay(tmp_path, CAR, *CAR_PARAMS, '--outages', '10:20:15')
    o = m['evaluation']['outages']
    assert o['windows'] == 3 and o['complete_windows'] == 2 and o['dropped_rows'] > 400
    names = [r['name'] for r in o['rows']]
    assert names[0] == 'aided observer (as configured)'
    assert {'naive from the last aided state', 'GNSS alone, last fix held',
            'GNSS alone, interpolated', 'Kalman filter (p, v, bias per axis)'} <= set(names)
    for r in o['rows']:
        assert r['metrics']['count'] == 2
        assert set(r['metrics']) >= {'end_drift_h_median_m', 'end_drift_h_p95_m',
                                     'end_drift_v_median_m', 'aided_position_h_rms_m',
                                     'aided_velocity_h_rms_mps'}
    assert 'outages 10:20:15' in capsys.readouterr().out


def test_simulated_gnss_on_a_flight(tmp_path: Path) -> None:
    m = _replay(tmp_path, FLIGHT, '--simulate-gnss', '5:1.0:2.0:0.1:3', '--param',
                'gnss_delay=0.1')
    a = m['aiding']
    assert a['simulated_gnss'] == '5:1.0:2.0:0.1:3' and a['rows']['gnss'] > 100
    assert a['counters']['gnss_accepted'] > 100 and a['valid_fraction'] > 0.8
    # aided, the flight's position error is bounded by the fixes, not naive's tens of m
    assert m['evaluation']['rows'][0]['metrics']['full_position_rms_m'] < 5.0
    again = _replay(tmp_path / 'b', FLIGHT, '--simulate-gnss', '5:1.0:2.0:0.1:3', '--param',
                    'gnss_delay=0.1')
    assert again['evaluation']['rows'][0]['metrics'] == m['evaluation']['rows'][0]['metrics']


@pytest.mark.parametrize('extra, match', [
    (['--outages', '10:20:15'], '--outages .* needs aiding'),
    (['--simulate-gnss', '5:1:2'], 'RATE:SIGMA_H:SIGMA_V:DELAY'),
    (['--simulate-gnss', '5:1:2:0.1', '--outages', '10:5'], 'PERIOD'),
])
def test_bad_aiding_flags_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                       extra: list[str], match: str) -> None:
    out = tmp_path / 'o'
    assert R.main([str(FLIGHT), '--out', str(out), '--no-plots', '--no-progress', *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('replay: error:')
    assert re.search(match, err[0]), err[0]
    assert not out.exists()


def test_missing_aiding_topic_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'o'
    assert R.main([str(FLIGHT), '--out', str(out), '--no-plots', '--no-progress', '--param',
                   'gnss_topic=/gnss/fix']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '/gnss/fix' in err[0]
    assert not out.exists()
