"""Jitted rotation twins agree with sim.conventions, and Euler/quaternion/DCM round trips hold."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import conventions as C
from sim.core import rotations as K

angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3, allow_nan=False)
comp = st.floats(-1.0, 1.0, allow_nan=False)
quat = st.tuples(comp, comp, comp, comp).filter(lambda q: np.linalg.norm(q) > 1e-3)
vec = st.tuples(*(st.floats(-100, 100, allow_nan=False),) * 3)


@settings(max_examples=200, deadline=None)
@given(quat)
def test_quat_to_dcm_matches_conventions(q):
    q = np.asarray(q) / np.linalg.norm(q)
    R = np.empty((3, 3))
    K.quat_to_dcm(*q, R)
    np.testing.assert_allclose(R, C.quat_to_dcm(q), atol=1e-14)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-13)
    assert abs(np.linalg.det(R) - 1.0) < 1e-13


@settings(max_examples=200, deadline=None)
@given(quat, vec)
def test_body_ned_rotation_and_inverse(q, v):
    q = np.asarray(q) / np.linalg.norm(q)
    n = np.array(K.body_to_ned(*q, *v))
    np.testing.assert_allclose(n, C.quat_to_dcm(q) @ np.asarray(v), atol=1e-11)
    back = np.array(K.ned_to_body(*q, *n))
    np.testing.assert_allclose(back, v, atol=1e-11)


@settings(max_examples=200, deadline=None)
@given(angle, pitch, angle)
def test_euler_quat_round_trip(phi, theta, psi):
    q = np.array(K.euler_to_quat(phi, theta, psi))
    np.testing.assert_allclose(q, C.euler_to_quat(phi, theta, psi), atol=1e-15)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14
    e = K.quat_to_euler(*q)
    # the twins agree up to the +-pi branch of atan2 (both name the same angle)
    de = (np.array(e) - np.array(C.quat_to_euler(q)) + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(de, 0.0, atol=1e-12)
    # round trip through the DCM: the rotation is the same (angles equal up to wrapping)
    np.testing.assert_allclose(C.euler_to_dcm(*e), C.euler_to_dcm(phi, theta, psi), atol=1e-12)
    d = (np.array(e) - np.array([phi, theta, psi]) + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(d, 0.0, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(quat)
def test_dcm_quat_round_trip(q):
    q = np.asarray(q) / np.linalg.norm(q)
    q2 = C.dcm_to_quat(C.quat_to_dcm(q))
    # q and -q are the same rotation
    assert min(np.linalg.norm(q2 - q), np.linalg.norm(q2 + q)) < 1e-12


@settings(max_examples=100, deadline=None)
@given(quat, vec)
def test_quat_rate_is_half_q_times_omega(q, w):
    q = np.asarray(q) / np.linalg.norm(q)
    dq = np.array(K.quat_rate(*q, *w))
    a, v = q[0], q[1:]
    ref = 0.5 * np.concatenate([[-v @ w], a * np.asarray(w) + np.cross(v, w)])
    np.testing.assert_allclose(dq, ref, atol=1e-12)
    assert abs(q @ dq) < 1e-10  # keeps the norm to first order


def test_quat_normalise_in_place():
    x = np.array([9.0, 2.0, 0.0, 0.0, 0.0, 7.0])
    n = K.quat_normalise(x, 1)
    assert n == 2.0
    np.testing.assert_array_equal(x, [9.0, 1.0, 0.0, 0.0, 0.0, 7.0])
