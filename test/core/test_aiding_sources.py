"""Aiding sources -> Measurements: closed-form geodesy and atmosphere, covariance rules."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from double_integrator_ros.core.aiding import (
    AXES,
    BaroConverter,
    BaroParams,
    GnssFixConverter,
    GnssFixParams,
    GnssVelocityConverter,
    GnssVelocityParams,
    Kind,
    LocalTangentPlane,
    OdometryConverter,
    OdometryParams,
    PoseConverter,
    PoseParams,
    SourceConverters,
    SourceId,
)
from double_integrator_ros.core.aiding.geodesy import (
    ISA_P0_PA,
    enu_to_world,
    pressure_altitude_m,
    pressure_altitude_slope_m_per_pa,
)
from double_integrator_ros.core.aiding.source_params import axes_mask
from double_integrator_ros.core.errors import ConfigError, InputError

DATUM = (37.721000009, -122.472299089, 31.6392)
M_PER_DEG_LAT = 110_996.0   # WGS-84 meridian arc per degree at 37.72 deg (closed form below)


def _ecef(lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    """WGS-84 geodetic -> ECEF, written out (the reference for pymap3d)."""
    a, f = 6378137.0, 1.0 / 298.257223563
    e2 = f * (2.0 - f)
    phi, lam = np.radians(lat), np.radians(lon)
    n = a / np.sqrt(1.0 - e2 * np.sin(phi) ** 2)
    return np.stack([(n + h) * np.cos(phi) * np.cos(lam), (n + h) * np.cos(phi) * np.sin(lam),
                     (n * (1.0 - e2) + h) * np.sin(phi)], axis=-1)


def _enu_reference(lat, lon, h, datum) -> np.ndarray:
    d = _ecef(lat, lon, h) - _ecef(*(np.array([x]) for x in datum))
    phi, lam = math.radians(datum[0]), math.radians(datum[1])
    r = np.array([[-math.sin(lam), math.cos(lam), 0.0],
                  [-math.sin(phi) * math.cos(lam), -math.sin(phi) * math.sin(lam), math.cos(phi)],
                  [math.cos(phi) * math.cos(lam), math.cos(phi) * math.sin(lam), math.sin(phi)]])
    return d @ r.T


def _fix(lat, lon, alt, status=0, cov=None, ctype=0, stamp=None) -> SimpleNamespace:
    lat, lon, alt = (np.atleast_1d(np.asarray(x, float)) for x in (lat, lon, alt))
    n = lat.shape[0]
    return SimpleNamespace(
        stamp_ns=np.arange(n, dtype=np.int64) * 100_000_000 if stamp is None else stamp,
        status=np.broadcast_to(status, (n,)), latitude_deg=lat, longitude_deg=lon,
        altitude_m=alt, position_covariance=np.broadcast_to(
            np.zeros(9) if cov is None else cov, (n, 9)),
        position_covariance_type=np.broadcast_to(ctype, (n,)))


# ------------------------------------------------------------------------ geodesy
@pytest.mark.parametrize('frame', ['enu', 'ned'])
def test_the_datum_is_zero_and_0_001_deg_north_is_111_m(frame: str) -> None:
    plane = LocalTangentPlane(*DATUM, world_frame=frame)
    p = plane.to_world([DATUM[0], DATUM[0] + 0.001], [DATUM[1]] * 2, [DATUM[2]] * 2)
    assert np.array_equal(p[0], [0.0, 0.0, 0.0])
    north = p[1, 1] if frame == 'enu' else p[1, 0]
    assert north == pytest.approx(0.001 * M_PER_DEG_LAT, abs=0.05)
    assert abs(p[1, 0 if frame == 'enu' else 1]) < 1e-6       # no east component
    assert p[1, 2] == pytest.approx(-9.7e-4 if frame == 'enu' else 9.7e-4, abs=1e-4)  # curvature


def test_east_and_up_in_both_frames() -> None:
    lat, lon, alt = DATUM
    east = 0.001 * math.radians(1.0) * 6378137.0 / math.sqrt(
        1 - 0.00669437999014 * math.sin(math.radians(lat)) ** 2) * math.cos(math.radians(lat))
    enu = LocalTangentPlane(*DATUM).to_world([lat, lat], [lon + 0.001, lon], [alt, alt + 10.0])
    ned = LocalTangentPlane(*DATUM, world_frame='ned').to_world(
        [lat, lat], [lon + 0.001, lon], [alt, alt + 10.0])
    assert enu[0, 0] == pytest.approx(east, abs=1e-3) and abs(enu[0, 1]) < 1e-3
    assert enu[1] == pytest.approx([0.0, 0.0, 10.0], abs=1e-9)
    assert np.allclose(ned, enu[:, [1, 0, 2]] * [1, 1, -1], atol=1e-12, rtol=0)


def test_pymap3d_equals_the_written_out_ecef_enu() -> None:
    rng = np.random.default_rng(1)
    lat = DATUM[0] + rng.uniform(-0.05, 0.05, 200)
    lon = DATUM[1] + rng.uniform(-0.05, 0.05, 200)
    alt = DATUM[2] + rng.uniform(-100, 500, 200)
    ours = LocalTangentPlane(*DATUM).to_world(lat, lon, alt)
    assert ours.shape == (200, 3)
    assert np.allclose(ours, _enu_reference(lat, lon, alt, DATUM), atol=1e-6, rtol=0)


def test_plane_errors() -> None:
    with pytest.raises(ConfigError, match=r'GNSS datum must be .* got \[91.0'):
        LocalTangentPlane(91.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match='GNSS datum'):
        LocalTangentPlane(0.0, float('nan'), 0.0)
    with pytest.raises(ConfigError, match="world_frame must be one of enu, ned, got 'nwu'"):
        LocalTangentPlane(0.0, 0.0, 0.0, 'nwu')
    with pytest.raises(InputError, match='1-D of one length'):
        LocalTangentPlane(0.0, 0.0, 0.0).to_world([0.0, 1.0], [0.0], [0.0])


def test_standard_atmosphere() -> None:
    assert pressure_altitude_m(ISA_P0_PA) == 0.0
    # the ICAO table: 1000 m at 89874.6 Pa, 5000 m at 54019.9 Pa
    assert pressure_altitude_m([89874.6, 54019.9]) == pytest.approx([1000.0, 5000.0], abs=0.5)
    assert pressure_altitude_m(ISA_P0_PA - 12.0) == pytest.approx(0.999, abs=0.002)
    h = 1e-3
    p = np.array([101325.0, 90000.0, 60000.0])
    numeric = (pressure_altitude_m(p + h) - pressure_altitude_m(p - h)) / (2 * h)
    assert np.allclose(pressure_altitude_slope_m_per_pa(p), numeric, rtol=1e-7)


# ------------------------------------------------------------------------ GNSS fix
@pytest.mark.parametrize('frame', ['enu', 'ned'])
def test_fix_datum_first_good_fix_and_dropped_rows(frame: str) -> None:
    conv = GnssFixConverter(GnssFixParams(), frame)
    assert conv.datum is None
    lat = [0.0, DATUM[0], float('nan'), DATUM[0] + 0.001, DATUM[0]]
    out = conv.convert(_fix(lat, [0.0] + [DATUM[1]] * 4, [0.0] + [DATUM[2]] * 4,
                            status=np.array([-1, 0, 0, 2, -2])))
    assert conv.datum == DATUM                   # the first good fix, not the no-fix row
    assert out.used.tolist() == [False, True, False, True, False] and out.dropped == 3
    assert len(out.rows) == 2 and out.rows.stamp_ns.tolist() == [100_000_000, 300_000_000]
    assert (out.rows.source == SourceId.GNSS).all() and (out.rows.kind == Kind.POSITION).all()
    assert np.array_equal(out.rows.value[0], [0.0, 0.0, 0.0])
    north = out.rows.value[1, 1 if frame == 'enu' else 0]
    assert north == pytest.approx(111.0, abs=0.1)
    # the nominal sigmas on world axes (covariance type 0 = unknown)
    assert out.rows.sigma.tolist() == [[1.5, 1.5, 3.0]] * 2
    again = conv.convert(_fix(DATUM[0], DATUM[1], DATUM[2] + 5.0))
    assert again.rows.value[0, 2] == pytest.approx(5.0 if frame == 'enu' else -5.0)


def test_fix_covariance_enu_to_ned_and_types() -> None:
    cov = np.diag([4.0, 9.0, 16.0]).ravel()                  # E, N, U variances
    for ctype, want_enu in ((0, [1.5, 1.5, 3.0]), (1, [2.0, 3.0, 4.0]), (2, [2.0, 3.0, 4.0]),
                            (3, [2.0, 3.0, 4.0])):
        enu = GnssFixConverter(GnssFixParams(datum=DATUM), 'enu').convert(
            _fix(*DATUM, cov=cov, ctype=ctype))
        ned = GnssFixConverter(GnssFixParams(datum=DATUM), 'ned').convert(
            _fix(*DATUM, cov=cov, ctype=ctype))
        assert enu.rows.sigma[0].tolist() == want_enu
        assert ned.rows.sigma[0].tolist() == [want_enu[1], want_enu[0], want_enu[2]]
    # zero variance on one axis: that axis falls back to the parameter; 1e6: unmeasured
    out = GnssFixConverter(GnssFixParams(datum=DATUM), 'enu').convert(
        _fix(*DATUM, cov=np.diag([0.0, 1.0, 1e6]).ravel(), ctype=2))
    assert out.rows.sigma[0, :2].tolist() == [1.5, 1.0] and np.isnan(out.rows.sigma[0, 2])
    assert np.isnan(out.rows.value[0, 2])


@pytest.mark.parametrize('axes', AXES)
def test_fix_axes_and_delay(axes: str) -> None:
    conv = GnssFixConverter(GnssFixParams(axes=axes, delay_s=0.25, datum=DATUM), 'ned')
    rows = conv.convert(_fix(DATUM[0] + 0.001, DATUM[1], DATUM[2] + 1.0)).rows
    assert rows.measured[0].tolist() == [c in axes for c in 'xyz']
    assert np.isnan(rows.value[0][~axes_mask(axes)]).all()
    assert rows.delay_ns.tolist() == [250_000_000]
    assert rows.time_ns.tolist() == [-250_000_000]


def test_datum_precedence_parameter_then_given_then_first_fix() -> None:
    other = (DATUM[0] + 0.01, DATUM[1], DATUM[2])
    assert GnssFixConverter(GnssFixParams(datum=DATUM), 'enu', datum=other).datum == DATUM
    conv = GnssFixConverter(GnssFixParams(), 'enu', datum=other)
    assert conv.datum == other
    assert conv.convert(_fix(*other)).rows.value[0].tolist() == [0.0, 0.0, 0.0]


def test_source_params_are_checked() -> None:
    with pytest.raises(ConfigError, match=r'GnssFixParams.sigma_h_m must be in \(0, 100\)'):
        GnssFixParams(sigma_h_m=0.0)
    with pytest.raises(ConfigError, match='GnssVelocityParams.sigma_mps'):
        GnssVelocityParams(sigma_mps=100.0)
    with pytest.raises(ConfigError, match=r'BaroParams.delay_s must be in \[0, 10\] s'):
        BaroParams(delay_s=-0.1)
    with pytest.raises(ConfigError, match="PoseParams.axes must be one of .* got 'w'"):
        PoseParams(axes='w')
    with pytest.raises(ConfigError, match="OdometryParams.use must be one of .* got 'all'"):
        OdometryParams(use='all')
    with pytest.raises(ConfigError, match='GNSS datum must be'):
        GnssFixParams(datum=(0.0, 200.0, 0.0))
    with pytest.raises(ConfigError, match='datum must be'):
        GnssFixParams(datum=(1.0, 2.0))


# ------------------------------------------------------------------------ GNSS velocity
def _twist(v, var6=None) -> SimpleNamespace:
    v = np.atleast_2d(np.asarray(v, float))
    cov = np.zeros((v.shape[0], 36))
    if var6 is not None:
        cov[:, [0, 7, 14, 21, 28, 35]] = var6
    return SimpleNamespace(stamp_ns=np.arange(v.shape[0], dtype=np.int64), linear_velocity_mps=v,
                           twist_covariance=cov)


def test_velocity_enu_to_ned_and_sigmas() -> None:
    tw = _twist([[1.0, 2.0, 3.0], [4.0, 5.0, 0.0]], [0.04, 0.09, 1e6, 1e6, 1e6, 1e6])
    enu = GnssVelocityConverter(GnssVelocityParams(), 'enu').convert(tw).rows
    ned = GnssVelocityConverter(GnssVelocityParams(), 'ned').convert(tw).rows
    assert (enu.kind == Kind.VELOCITY).all() and (enu.source == SourceId.GNSS_VELOCITY).all()
    assert enu.value[:, :2].tolist() == [[1.0, 2.0], [4.0, 5.0]]
    assert ned.value[:, :2].tolist() == [[2.0, 1.0], [5.0, 4.0]]
    assert np.isnan(enu.value[:, 2]).all() and np.isnan(ned.value[:, 2]).all()  # var 1e6
    assert enu.sigma[0, :2] == pytest.approx([0.2, 0.3])
    assert ned.sigma[0, :2] == pytest.approx([0.3, 0.2])
    full = GnssVelocityConverter(GnssVelocityParams(sigma_mps=0.5), 'ned').convert(
        _twist([1.0, 2.0, 3.0])).rows               # all-zero covariance: the parameter
    assert full.value[0].tolist() == [2.0, 1.0, -3.0]
    assert full.sigma[0].tolist() == [0.5, 0.5, 0.5]


def test_velocity_rows_without_a_measured_axis_are_dropped() -> None:
    out = GnssVelocityConverter(GnssVelocityParams(axes='z'), 'enu').convert(
        _twist([[1.0, 2.0, 3.0], [1.0, 2.0, float('nan')]], [1.0, 1.0, -1.0, 0, 0, 0]))
    assert out.used.tolist() == [False, False] and len(out.rows) == 0   # z: var -1, then NaN


# ------------------------------------------------------------------------ barometer
def _baro(p, var=0.0) -> SimpleNamespace:
    p = np.atleast_1d(np.asarray(p, float))
    return SimpleNamespace(stamp_ns=np.arange(p.shape[0], dtype=np.int64), fluid_pressure_pa=p,
                           variance_pa2=np.broadcast_to(var, p.shape))


@pytest.mark.parametrize('frame', ['enu', 'ned'])
def test_baro_height_above_the_first_sample(frame: str) -> None:
    conv = BaroConverter(BaroParams(sigma_m=0.7), frame)
    out = conv.convert(_baro([float('nan'), ISA_P0_PA, ISA_P0_PA - 12.0, -1.0]))
    assert conv.reference_pa == ISA_P0_PA
    assert out.used.tolist() == [False, True, True, False]
    z = out.rows.value[:, 2]
    sign = 1.0 if frame == 'enu' else -1.0
    assert z[0] == 0.0 and z[1] == pytest.approx(sign * 0.999, abs=0.002)
    assert np.isnan(out.rows.value[:, :2]).all() and np.isnan(out.rows.sigma[:, :2]).all()
    assert out.rows.sigma[:, 2].tolist() == [0.7, 0.7]      # variance 0: the parameter
    later = conv.convert(_baro(ISA_P0_PA - 24.0)).rows       # the reference stays
    assert later.value[0, 2] == pytest.approx(sign * 1.998, abs=0.004)


def test_baro_sigma_from_the_variance() -> None:
    conv = BaroConverter(BaroParams(), 'enu')
    rows = conv.convert(_baro([90000.0, 90000.0, 90000.0], np.array([4.0, 0.0, -1.0]))).rows
    slope = abs(float(pressure_altitude_slope_m_per_pa(90000.0)))
    assert rows.sigma[0, 2] == pytest.approx(2.0 * slope) and rows.sigma[1, 2] == 0.5
    assert len(rows) == 2                                     # variance < 0: unmeasured row
    assert conv.reference_pa == 90000.0


# ------------------------------------------------------------------------ odometry, pose
def _odom(n: int = 2) -> SimpleNamespace:
    pc = np.zeros((n, 36))
    pc[:, [0, 7, 14]] = [0.01, 0.04, 0.0]
    tc = np.zeros((n, 36))
    tc[:, [0, 7, 14]] = [0.0, 1e6, 0.0009]
    return SimpleNamespace(stamp_ns=np.arange(n, dtype=np.int64) + 5,
                           position_m=np.arange(3 * n, dtype=float).reshape(n, 3),
                           pose_covariance=pc, linear_velocity_mps=np.ones((n, 3)),
                           twist_covariance=tc)


@pytest.mark.parametrize('use', ['position', 'velocity', 'both'])
def test_odometry_rows_per_use(use: str) -> None:
    conv = OdometryConverter(OdometryParams(use=use, sigma_position_m=0.3,
                                            sigma_velocity_mps=0.05, delay_s=0.01))
    out = conv.convert(_odom())
    assert out.used.all()
    kinds = {'position': [Kind.POSITION], 'velocity': [Kind.VELOCITY_BODY],
             'both': [Kind.POSITION, Kind.VELOCITY_BODY]}[use]
    assert out.rows.kind.tolist() == [k for k in kinds for _ in range(2)]
    assert (out.rows.source == SourceId.ODOMETRY).all()
    assert (out.rows.delay_ns == 10_000_000).all()
    for k in range(len(out.rows)):
        if out.rows.kind[k] == Kind.POSITION:
            assert out.rows.sigma[k].tolist() == pytest.approx([0.1, 0.2, 0.3])
        else:
            assert out.rows.sigma[k, [0, 2]].tolist() == pytest.approx([0.05, 0.03])
            assert np.isnan(out.rows.sigma[k, 1])


def test_pose_rows_and_axes() -> None:
    out = PoseConverter(PoseParams(sigma_m=0.25, axes='xy')).convert(_odom(3))
    assert len(out.rows) == 3 and (out.rows.source == SourceId.POSE).all()
    assert out.rows.value[:, :2].tolist() == [[0.0, 1.0], [3.0, 4.0], [6.0, 7.0]]
    assert np.allclose(out.rows.sigma[:, :2], [[0.1, 0.2]] * 3)
    assert np.isnan(out.rows.value[:, 2]).all()


def test_one_message_equals_a_batch_of_one() -> None:
    one = SimpleNamespace(stamp_ns=7, status=0, latitude_deg=DATUM[0] + 1e-4,
                          longitude_deg=DATUM[1], altitude_m=DATUM[2],
                          position_covariance=(1.0, 0, 0, 0, 2.0, 0, 0, 0, 3.0),
                          position_covariance_type=2)
    a = GnssFixConverter(GnssFixParams(datum=DATUM)).convert(one).rows
    b = GnssFixConverter(GnssFixParams(datum=DATUM)).convert(
        _fix(one.latitude_deg, one.longitude_deg, one.altitude_m,
             cov=np.array(one.position_covariance), ctype=2, stamp=np.array([7]))).rows
    for f in ('stamp_ns', 'delay_ns', 'source', 'kind', 'value', 'sigma'):
        assert np.array_equal(getattr(a, f), getattr(b, f))


def test_source_converters_merge_in_stamp_order() -> None:
    conv = SourceConverters(gnss=GnssFixConverter(GnssFixParams(datum=DATUM)),
                            baro=BaroConverter(BaroParams()),
                            pose=PoseConverter(PoseParams()))
    batches = SimpleNamespace(
        gnss=_fix([DATUM[0], 0.0], [DATUM[1]] * 2, [DATUM[2]] * 2, status=np.array([0, -1]),
                  stamp=np.array([30, 10])),
        gnss_velocity=_twist([1.0, 2.0, 3.0]),          # no converter: ignored
        baro=_baro([ISA_P0_PA, ISA_P0_PA]), odometry=None, pose=_odom(1))
    rows, dropped = conv.convert(batches)
    assert rows.stamp_ns.tolist() == [0, 1, 5, 30]
    assert rows.source.tolist() == [SourceId.BARO, SourceId.BARO, SourceId.POSE, SourceId.GNSS]
    assert dropped == {SourceId.GNSS: 1, SourceId.BARO: 0, SourceId.POSE: 0}
    assert len(SourceConverters().convert(batches)[0]) == 0


def test_enu_to_world_checks_the_frame() -> None:
    with pytest.raises(ConfigError, match="world_frame must be one of enu, ned, got 'xyz'"):
        enu_to_world([1.0, 2.0, 3.0], 'xyz')
