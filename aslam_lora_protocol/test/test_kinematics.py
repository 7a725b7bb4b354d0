"""Mecanum kinematics (paper eq. 1-2, ros2_controllers wheel order FL, FR, RR, RL)."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from aslam_lora_protocol.kinematics import (
    FL,
    FR,
    RL,
    RR,
    MecanumGeometry,
    body_velocity,
    limit_twist,
    wheel_speeds,
)

G = MecanumGeometry(wheel_radius_m=0.05, l_m=0.2, b_m=0.15)     # l + b = 0.35


@pytest.mark.parametrize('twist, wheels', [
    ((0.5, 0.0, 0.0), (10.0, 10.0, 10.0, 10.0)),         # forward: every wheel rolls forward
    ((0.0, 0.5, 0.0), (-10.0, 10.0, -10.0, 10.0)),       # strafe left: FL, RR back; FR, RL on
    ((0.0, 0.0, 1.0), (-7.0, 7.0, 7.0, -7.0)),           # CCW: left side back, right side on
    ((0.1, 0.2, 0.5), (-5.5, 9.5, 1.5, 2.5)),            # (0.1 -/+ 0.2 -/+ 0.175) / 0.05
])
def test_hand_computed(twist, wheels):
    assert wheel_speeds(*twist, G) == pytest.approx(wheels)
    assert body_velocity(wheels, G) == pytest.approx(twist)


def test_wheel_order_constants():
    assert (FL, FR, RR, RL) == (0, 1, 2, 3)


@settings(max_examples=200, deadline=None)
@given(st.floats(-2, 2), st.floats(-2, 2), st.floats(-4, 4),
       st.floats(0.02, 0.2), st.floats(0.05, 0.6), st.floats(0.05, 0.6))
def test_round_trip(vx, vy, wz, r, l_m, b_m):
    g = MecanumGeometry(r, l_m, b_m)
    assert body_velocity(wheel_speeds(vx, vy, wz, g), g) == pytest.approx((vx, vy, wz),
                                                                          abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-30, 30), min_size=4, max_size=4))
def test_forward_is_the_pseudo_inverse(w):
    """Eq. (2) = pinv(eq. 1): slipping wheel sets map to the least-squares body twist."""
    expected = np.linalg.pinv(G.inverse_matrix()) @ np.array(w)
    assert body_velocity(w, G) == pytest.approx(tuple(expected), abs=1e-9)


def test_limit_twist_scales_uniformly():
    vx, vy, wz = limit_twist(1.0, 0.5, 0.0, G, 0.5, 0.5, 1.0)
    assert (vx, vy, wz) == pytest.approx((0.5, 0.25, 0.0))          # direction kept
    vx, vy, wz = limit_twist(0.5, 0.0, 0.0, G, 1, 1, 1, max_wheel_radps=5.0)
    assert np.max(np.abs(wheel_speeds(vx, vy, wz, G))) == pytest.approx(5.0)


def test_bad_geometry():
    with pytest.raises(ValueError, match='wheel_radius_m'):
        MecanumGeometry(0.0, 0.2, 0.2)
