"""Properties over the flight envelope (hypothesis): finite dynamics, proper rotations and
consistent attitude representations (MODEL.md sections 1, 3; Table 9.1 input limits)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import mjheli
from mjheli.physics import frames
from mjheli.physics.state import N_STATES

MODEL = mjheli.ReferenceModel()


def bounded(limit: float):
    return st.floats(-limit, limit, allow_nan=False, allow_infinity=False)


ANGLE = bounded(1.2)  # |phi|, |theta| <= 1.2 rad: away from the 3-2-1 singularity
YAW = st.floats(-math.pi, math.pi, allow_nan=False)  # any heading

states = st.tuples(
    bounded(100.0), bounded(100.0), bounded(100.0),  # position (does not enter the dynamics)
    bounded(15.0), bounded(15.0), bounded(10.0),  # u, v, w [m/s]
    ANGLE, ANGLE, YAW,  # phi, theta, psi
    bounded(2.0), bounded(2.0), bounded(2.0),  # p, q, r [rad/s]
    bounded(0.05), bounded(0.05), bounded(2.0), bounded(2.0),  # flybar flap [rad] and its rate [rad/s]
    bounded(0.05), bounded(0.05), bounded(0.1),  # tip-path plane and gyro state (constant in the report's model)
).map(np.array)
inputs = st.tuples(
    bounded(0.175), bounded(0.175),  # u_lat, u_long [rad], Table 9.1
    st.floats(0.0, 0.175, allow_nan=False),  # u_col [rad]
    bounded(52.0),  # u_ped [N]
).map(np.array)
eulers = st.tuples(ANGLE, ANGLE, YAW)


def quaternion_matrix(qw, qx, qy, qz) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), the standard active form."""
    return np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
        [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
        [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
    ])


def angle_difference(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


@given(state=states, u=inputs)
def test_derivatives_finite_over_envelope(state, u):
    """Section 3 + rotor: all derivatives are finite anywhere in the flight envelope."""
    d = MODEL.derivatives(state, u)
    assert d.shape == (N_STATES,)
    assert np.all(np.isfinite(d)), dict(zip(mjheli.physics.state.STATE_NAMES, d))


@given(angles=eulers)
def test_body_to_earth_is_a_proper_rotation(angles):
    """Section 1: R_sb is orthonormal with det +1 (to 1e-12)."""
    m = np.array(frames.body_to_earth(*angles)).reshape(3, 3)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(m) - 1.0) <= 1e-12


@given(angles=eulers)
def test_body_to_earth_is_the_transposed_3_2_1_product(angles):
    """Section 1: R_sb = (Cx(phi) Cy(theta) Cz(psi))^T (4.4)-(4.8)."""
    phi, th, psi = angles
    cx = np.array([[1, 0, 0], [0, math.cos(phi), math.sin(phi)], [0, -math.sin(phi), math.cos(phi)]])
    cy = np.array([[math.cos(th), 0, -math.sin(th)], [0, 1, 0], [math.sin(th), 0, math.cos(th)]])
    cz = np.array([[math.cos(psi), math.sin(psi), 0], [-math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(np.array(frames.body_to_earth(*angles)).reshape(3, 3), (cx @ cy @ cz).T, atol=1e-14)


@given(angles=eulers)
def test_euler_matrix_euler_round_trip(angles):
    """Euler -> matrix -> Euler returns the angles to 1e-9 rad (|theta| <= 1.2)."""
    back = frames.matrix_to_euler(frames.body_to_earth(*angles))
    for a, b in zip(angles, back):
        assert angle_difference(a, b) <= 1e-9


@given(angles=eulers)
def test_euler_quaternion_euler_round_trip(angles):
    """Euler -> quaternion -> Euler returns the angles to 1e-9 rad; the quaternion is unit."""
    q = frames.euler_to_quaternion(*angles)
    assert abs(math.fsum(c * c for c in q) - 1.0) <= 1e-12
    back = frames.quaternion_to_euler(*q)
    for a, b in zip(angles, back):
        assert angle_difference(a, b) <= 1e-9


@given(angles=eulers)
def test_quaternion_and_matrix_agree(angles):
    """The quaternion of (phi, theta, psi) rotates like R_sb (to 1e-12)."""
    q = frames.euler_to_quaternion(*angles)
    m = np.array(frames.body_to_earth(*angles)).reshape(3, 3)
    np.testing.assert_allclose(quaternion_matrix(*q), m, atol=1e-12)


@given(angles=eulers, vector=st.tuples(bounded(10.0), bounded(10.0), bounded(10.0)))
def test_rotate_matches_matrix_product(angles, vector):
    """frames.rotate is the matrix-vector product."""
    m = frames.body_to_earth(*angles)
    np.testing.assert_allclose(frames.rotate(m, *vector), np.array(m).reshape(3, 3) @ np.array(vector), atol=1e-12)
