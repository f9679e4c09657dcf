"""The aided observer (core.aiding): closed-form steady states, delay, gate, outages, bits."""

from __future__ import annotations

import numpy as np
import pytest

from double_integrator_ros.core import IntegratorParams
from double_integrator_ros.core.aiding import AidingConfig, Kind, Measurements, SourceId
from double_integrator_ros.core.aiding.gains import channel_gains, paper_k
from double_integrator_ros.core.aiding.observer import OUT, AidedObserver, FuseStatus
from double_integrator_ros.core.aiding.pipeline import AidedPipeline
from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.estimation.pipeline import ImuPipeline

P = IntegratorParams(epsilon=0.1, k1=1e-6, k2=1e-3, k3=1.0, alpha3=1.0)
DT_NS = 10_000_000     # 100 Hz IMU
NOISE = 0.3
T0 = 10**9


def _run(bias, n_s=120.0, every=10, delay_ns=0, glitch=None, outage=None, cfg=None,
         truth=lambda t: (0.0, 0.0, 0.0)):
    """A platform at the truth position, IMU with a constant bias, fixes every ``every``."""
    ob = AidedObserver(cfg or AidingConfig(), P)
    n = int(n_s * 100)
    pos = np.empty((n, 3))
    pend = []
    for k in range(n):
        st = T0 + k * DT_NS
        while pend and pend[0][0] <= st:
            ob.fuse(pend.pop(0)[1])
        ob.step(st, *bias)
        pos[k] = ob.outputs[OUT.P:OUT.P + 3]
        t = k * DT_NS * 1e-9
        if k % every == 0 and not (outage and outage[0] <= t < outage[1]):
            z = np.array(truth(t), dtype=float)
            if glitch is not None and glitch(k):
                z = z + np.array([30.0, -20.0, 0.0])
            row = Measurements.rows([st + delay_ns], SourceId.GNSS, Kind.POSITION, [z],
                                    [0.5, 0.5, 1.0], delay_s=delay_ns * 1e-9)
            pend.append((st + delay_ns, row))
    return ob, pos


def test_gains_triple_pole_and_paper_k() -> None:
    g = channel_gains(2.5)      # ArduPilot's triple pole
    assert np.allclose(np.roots([1.0, g.c2, g.c1, g.c0]), -0.4, atol=1e-4)
    assert np.allclose(np.roots([1.0, g.l1, g.c1, g.c0]), -0.4, atol=1e-4)
    assert np.allclose(np.roots([1.0, g.c2v, g.c0v]), -0.4, atol=1e-6)
    g = channel_gains(1.0, 20.0)
    assert np.allclose(sorted(np.roots([1.0, g.c2, g.c1, g.c0]).real), [-1, -1, -0.05],
                       atol=1e-4)
    assert np.allclose(sorted(np.roots([1.0, g.c2v, g.c0v]).real), [-1, -0.05])
    k1, k2 = paper_k(g, P)
    assert k1 * P.epsilon / P.k3 == pytest.approx(g.c1)
    assert k2 * P.epsilon ** 2 / P.k3 == pytest.approx(g.c2)
    with pytest.raises(ConfigError, match='time_constant_h_s'):
        AidingConfig(time_constant_h_s=0.0)
    with pytest.raises(ConfigError, match='alpha'):
        AidingConfig(alpha=1.5)


@pytest.mark.parametrize('alpha', [1.0, 0.5])
def test_constant_bias_leaves_no_steady_error(alpha: float) -> None:
    ob, pos = _run((0.1, -0.1, 0.1), cfg=AidingConfig(alpha=alpha, bias_time_constant_s=5.0))
    if alpha == 1.0:
        assert np.abs(pos[-1000:]).max() < 0.01          # < 1 cm
    else:   # the power law's strong pull on small innovations: a ~1 cm limit cycle
        assert np.abs(pos[-1000:]).max() < 0.02
        assert np.abs(pos[-1000:].mean(axis=0)).max() < 0.005
    assert np.allclose(ob.outputs[OUT.B:OUT.B + 3], (0.1, -0.1, 0.1), atol=1e-3)


def test_a_late_row_is_fused_at_its_own_time() -> None:
    """A moving platform, fixes 300 ms late with the delay known: no bias, a little noise.

    The innovation is taken at the row's own time, so the mean error does not move (applied
    at arrival it would lag 1.5 m at 5 m/s); the published estimate lacks the rows not yet
    arrived, which costs < 25 % RMS at 300 ms (measured 17 %).
    """
    def truth(t):
        return (5.0 * t, 2.0 * np.sin(0.5 * t), 0.0)

    tt = np.arange(6000) * DT_NS * 1e-9
    ref = np.array([truth(t) for t in tt])
    e0 = _run_moving(truth, 0)[1][2000:] - ref[2000:]
    e3 = _run_moving(truth, 300_000_000)[1][2000:] - ref[2000:]
    assert np.allclose(e3.mean(axis=0), e0.mean(axis=0), atol=0.02)   # arrival: 1.5 m
    assert np.sqrt(np.mean(e3 ** 2)) < 1.25 * np.sqrt(np.mean(e0 ** 2))


def _run_moving(truth, delay_ns):
    # ArduPilot's triple pole (a short transient: this is about the delay, not the defaults)
    ob = AidedObserver(AidingConfig(time_constant_h_s=2.5, time_constant_v_s=2.5,
                                    bias_time_constant_s=2.5), P)
    n = 6000
    out = np.empty((n, 3))
    pend = []
    rng = np.random.default_rng(3)
    for k in range(n):
        st = T0 + k * DT_NS
        t = k * DT_NS * 1e-9
        while pend and pend[0][0] <= st:
            ob.fuse(pend.pop(0)[1])
        a = (0.0, -0.5 * np.sin(0.5 * t), 0.0)
        ob.step(st, a[0] + 0.05, a[1] - 0.05, a[2])
        out[k] = ob.outputs[OUT.P:OUT.P + 3]
        if k % 10 == 0:
            z = np.array(truth(t)) + rng.normal(0, NOISE, 3)
            pend.append((st + delay_ns, Measurements.rows(
                [st + delay_ns], SourceId.GNSS, Kind.POSITION, [z], [0.3, 0.3, 0.3],
                delay_s=delay_ns * 1e-9)))
    return ob, out


def test_glitches_are_gated_and_a_persistent_jump_resets() -> None:
    ob, pos = _run((0.0, 0.0, 0.0), glitch=lambda k: k % 200 == 100)
    c = ob.counters()
    assert c['gnss_rejected'] >= 50 and c['gnss_reset'] == 0
    assert np.abs(pos[-500:]).max() < 0.05
    # a jump that stays: rejected for reset_after_s, then the state follows it
    ob, pos = _run((0.0, 0.0, 0.0), glitch=lambda k: k >= 6000)
    c = ob.counters()
    assert c['gnss_reset'] == 1
    assert np.allclose(pos[-1, :2], (30.0, -20.0), atol=0.1)


def test_outage_continues_on_the_imu_with_the_learned_bias() -> None:
    ob, pos = _run((0.2, 0.0, 0.0), outage=(90.0, 100.0),
                   cfg=AidingConfig(bias_time_constant_s=5.0))
    k = int(99.9 * 100)
    assert abs(pos[k, 0]) < 0.5      # bias learned: no 0.5 * 0.2 * 10^2 = 10 m drift
    assert ob.counters()['gnss_late'] == 0


def test_history_bound_makes_rows_late() -> None:
    ob = AidedObserver(AidingConfig(history_s=0.5), P)
    for k in range(200):
        ob.step(T0 + k * DT_NS, 0.0, 0.0, 0.0)
    row = Measurements.rows([T0 + 50 * DT_NS], SourceId.GNSS, Kind.POSITION, [[0, 0, 0]], 1.0)
    assert ob.fuse(row)[0] == FuseStatus.LATE


def _imu(n, seed=0):
    rng = np.random.default_rng(seed)
    st = T0 + np.arange(n, dtype=np.int64) * DT_NS
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1)) + rng.normal(0, 0.05, (n, 3))
    acc[:, 0] += 0.5 * np.sin(np.arange(n) * 0.01)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    return st, acc, q


def test_node_and_replay_paths_give_the_same_bits() -> None:
    n = 3000
    st, acc, q = _imu(n)
    rows = Measurements.concatenate([
        Measurements.rows(st[::10] + 3_000_000, SourceId.GNSS, Kind.POSITION,
                          np.random.default_rng(1).normal(0, 0.5, (n // 10, 3)), 0.5,
                          delay_s=0.05),
        Measurements.rows(st[5::10], SourceId.GNSS_VELOCITY, Kind.VELOCITY,
                          np.zeros((n // 10, 3)), 0.2)])
    cfg = PipelineConfig(params=P, stillness=True)
    a = AidedPipeline(ImuPipeline(cfg), AidingConfig())
    po, ao = a.process(st, acc, q, None, None, np.zeros((n, 3)), rows)
    b = AidedPipeline(ImuPipeline(cfg), AidingConfig())
    b.add(rows)
    live = np.empty((n, OUT.SIZE))
    for k in range(n):
        b.process_one(int(st[k]), *acc[k], *q[k], True)
        live[k] = b.observer.outputs
    assert np.array_equal(live[:, OUT.P:OUT.P + 3], ao.position_m)
    assert np.array_equal(live[:, OUT.V:OUT.V + 3], ao.velocity_mps)
    assert np.array_equal(live[:, OUT.PVAR:OUT.PVAR + 3], ao.position_variance_m2)


def test_a_moving_reference_vetoes_stillness() -> None:
    n = 2000
    st, acc, q = _imu(n)
    acc[:, :] = [0.0, 0.0, 9.80665]          # looks perfectly still
    rows = Measurements.rows(st[::10], SourceId.GNSS_VELOCITY, Kind.VELOCITY,
                             np.tile([15.0, 0.0, 0.0], (n // 10, 1)), 0.2)
    cfg = PipelineConfig(params=P, stillness=True)
    a = AidedPipeline(ImuPipeline(cfg), AidingConfig())
    po, ao = a.process(st, acc, q, None, None, np.zeros((n, 3)), rows)
    c = a.pipeline.counters()
    assert c['zero_velocity_updates'] == 0 and c['still_vetoed'] > 0
    assert not po.still.any()
    # the same without the reference: still
    b = ImuPipeline(cfg)
    assert b.process(st, acc, q, None, None, np.zeros((n, 3))).still.any()
