"""Kinematics helpers against independent references: shapes, integer input, quaternions."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ddmr_mj.core.kinematics import chord_step, guidance_step, yaw_from_quat
from ddmr_mj.core.numbers import ScalarOps, VectorOps
from ddmr_mj.estimation import NavModel
from ddmr_mj.sensing.sensors import SensorConfig


@pytest.fixture(scope="module")
def nav(params, calib):
    return NavModel.build(params, calib, SensorConfig(), 0.02)


def test_yaw_from_quat_is_the_zyx_yaw_of_any_rotation():
    """Against scipy's Euler angles (ZYX: yaw, then pitch, then roll), for rotations with
    roll and pitch too, whose yaw the loop reads from MuJoCo's (w, x, y, z) quaternion."""
    rng = np.random.default_rng(0)
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(-1.2, 1.2, 200),
                              rng.uniform(-np.pi, np.pi, 200)])
    rot = Rotation.from_euler("ZYX", angles)
    xyzw = rot.as_quat()
    wxyz = xyzw[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(yaw_from_quat(wxyz), angles[:, 0], atol=1e-12)
    half = np.array([[math.cos(0.3), 0.0, 0.0, math.sin(0.3)]])  # a pure yaw of 0.6 rad
    assert yaw_from_quat(half)[0] == pytest.approx(0.6, abs=1e-15)
    assert yaw_from_quat(wxyz[0]) == pytest.approx(angles[0, 0], abs=1e-12)  # one (4,)


def test_chord_step_moves_along_the_mid_heading_and_sideways():
    out = chord_step(np.array([1.0, 2.0, 0.1]), 0.5, 0.2, 0.01)
    mid = 0.2
    np.testing.assert_allclose(out, [1.0 + 0.5 * math.cos(mid) - 0.01 * math.sin(mid),
                                     2.0 + 0.5 * math.sin(mid) + 0.01 * math.cos(mid), 0.3],
                               rtol=0, atol=1e-15)


@pytest.mark.parametrize("pose_shape, d_shape, out_shape", [((3,), (5,), (5, 3)),
                                                            ((5, 3), (), (5, 3)),
                                                            ((4, 3), (4,), (4, 3))])
def test_chord_step_broadcasts_poses_against_increments(pose_shape, d_shape, out_shape):
    pose = np.full(pose_shape, 0.25)
    d = np.full(d_shape, 0.1)
    out = chord_step(pose, d, 0.5 * d, 0.0 * d)
    assert out.shape == out_shape
    np.testing.assert_allclose(out[..., 2], 0.25 + 0.05)


@pytest.mark.parametrize("pose_shape, u_shape, out_shape", [((3,), (5, 2), (5, 3)),
                                                            ((5, 3), (2,), (5, 3)),
                                                            ((4, 3), (4, 2), (4, 3))])
def test_guidance_step_broadcasts_poses_against_inputs(pose_shape, u_shape, out_shape):
    out = guidance_step(np.full(pose_shape, 0.1), np.full(u_shape, 0.2), 0.02, 0.0)
    assert out.shape == out_shape
    np.testing.assert_allclose(out[..., 2], 0.1 + 0.2 * 0.02)


def test_integer_states_and_inputs_are_computed_in_floating_point(nav):
    """A state or input given as integers (a user's unit pose, say) must not be truncated."""
    x_int = np.array([0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0])
    moved = nav.motion(x_int, 0.01, 0.005)
    np.testing.assert_array_equal(moved, nav.motion(x_int.astype(float), 0.01, 0.005))
    assert moved.dtype == float and moved[0] > 0.0
    scalar = nav.motion(x_int, 0.01, 0.005, ops=ScalarOps)
    np.testing.assert_array_equal(scalar, moved)
    for ops, x in ((ScalarOps, x_int), (VectorOps, x_int[None])):  # the loop's one pass
        predicted, _, _ = nav.linearise(ops, x, 0.01, 0.005)
        np.testing.assert_array_equal(np.reshape(predicted, -1), moved)
    out = guidance_step(np.array([0, 0, 1]), np.array([1, 1]), 0.02, 0.0)
    np.testing.assert_allclose(out, [0.02 * math.cos(1.0), 0.02 * math.sin(1.0), 1.02])


def test_the_tilt_sines_are_the_world_z_axis_in_the_body_frame():
    """Survivor W17 (fourteenth set): the spin calibration's pitch sine with its z x
    product's sign flipped (the loop's had its own copy of the expression). On random unit
    quaternions the roll and pitch sines are the rotation matrix's ``R[2, 1]`` and
    ``-R[2, 0]``, exactly, and for a small roll or pitch alone they are its sine."""
    import mujoco

    from ddmr_mj.core.kinematics import tilt_sines

    rng = np.random.default_rng(11)
    for q in rng.standard_normal((200, 4)):
        q /= np.linalg.norm(q)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        r = m.reshape(3, 3)
        roll, pitch = tilt_sines(*q)
        assert roll == pytest.approx(r[2, 1], abs=1e-12)
        assert pitch == pytest.approx(-r[2, 0], abs=1e-12)
    for axis, k in ((np.array([1.0, 0, 0]), 0), (np.array([0, 1.0, 0]), 1)):
        q = np.concatenate([[math.cos(0.01)], math.sin(0.01) * axis])  # 0.02 rad about it
        assert tilt_sines(*q)[k] == pytest.approx(math.sin(0.02), rel=1e-12)
        assert tilt_sines(*q)[1 - k] == 0.0


def test_every_heading_is_cs_atan2_on_both_backends_and_in_the_compiled_loop():
    """The loop's heading (``pose_of``, ``yaw_from_quat``) and the compiled loop's are C's
    ``atan2``, bit for bit, on floats and on arrays. NumPy's own ``arctan2`` takes a vector
    path on CPUs with AVX-512 that differs in the last bit for about 7% of arguments (found
    on an AMD EPYC: the compiled loop's headings then differed from the Python loop's)."""
    import numba

    rng = np.random.default_rng(5)
    y, x = rng.standard_normal((2, 20000)) * 10.0 ** rng.uniform(-3, 3, (2, 20000))
    c = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    compiled = numba.njit(lambda a, b: math.atan2(a, b))
    assert VectorOps.arctan2(y, x).tobytes() == c.tobytes()
    assert [ScalarOps.arctan2(a, b) for a, b in zip(y[:2000], x[:2000], strict=True)] == \
        c[:2000].tolist()
    assert [compiled(a, b) for a, b in zip(y[:2000], x[:2000], strict=True)] == \
        c[:2000].tolist()
    half = rng.uniform(-math.pi, math.pi, 5000) / 2.0  # unit quaternions about z, tilted
    q = np.stack([np.cos(half), 0.01 * y[:5000] / 100, 0.01 * x[:5000] / 100,
                  np.sin(half)], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, qx, qy, z = q.T
    assert yaw_from_quat(q).tobytes() == np.array(
        [math.atan2(a, b) for a, b in zip(2.0 * (w * z + qx * qy),
                                         1.0 - 2.0 * (qy * qy + z * z), strict=True)]).tobytes()
