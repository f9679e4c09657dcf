from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core import frames
from double_integrator_ros.core.errors import ConfigError, InputError


def _rotmat(q):
    x, y, z, w = np.asarray(q) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_gravity_vectors_rep103():
    assert np.array_equal(frames.gravity_vector('enu', 9.8), [0.0, 0.0, -9.8])
    assert np.array_equal(frames.gravity_vector('ned', 9.8), [0.0, 0.0, 9.8])
    assert np.array_equal(frames.specific_force_at_rest('enu', 9.8), [0.0, 0.0, 9.8])
    with pytest.raises(ConfigError, match=r"world_frame must be one of enu, ned, got 'xyz'"):
        frames.gravity_vector('xyz')


def test_rotate_quarter_turn_about_z():
    q = frames.quat_from_axis_angle([0, 0, 1], math.pi / 2)
    np.testing.assert_allclose(frames.rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(frames.rotate(q, [0.0, 1.0, 0.0], inverse=True),
                               [1.0, 0.0, 0.0], atol=1e-15)


def test_rotate_matches_rotation_matrix_vectorised_and_scalar():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(50, 3))
    got = frames.rotate(q, v)
    want = np.einsum('nij,nj->ni', np.stack([_rotmat(qq) for qq in q]), v)
    np.testing.assert_allclose(got, want, atol=1e-14)
    back = frames.rotate(q, got, inverse=True)
    np.testing.assert_allclose(back, v, atol=1e-14)
    out = np.empty(3)
    qn = frames._as_quat(q)  # the normalisation rotate() applies
    for k in range(50):
        frames.rotate_scalar(*qn[k], *v[k], out)
        assert np.array_equal(out, got[k])  # same formula, same bits


def test_world_acceleration_removes_gravity_for_a_still_tilted_imu():
    q = frames.quat_from_axis_angle([1.0, 2.0, 0.5], 0.7)
    for world in frames.WORLD_FRAMES:
        f_world = frames.specific_force_at_rest(world, 9.80665)
        f_body = frames.rotate(q, f_world, inverse=True)
        np.testing.assert_allclose(frames.world_acceleration(q, f_body, world, 9.80665),
                                   0.0, atol=1e-14)


def test_has_orientation_rep145():
    assert list(frames.has_orientation([-1.0, 0.0, 0.01])) == [False, True, True]


def test_rotate_rejects_non_unit_quaternion():
    with pytest.raises(InputError, match=r'quaternions must be unit length.*0\.'):
        frames.rotate([0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r'4 components'):
        frames.rotate([0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r'rotation axis must be non-zero'):
        frames.quat_from_axis_angle([0, 0, 0], 1.0)
