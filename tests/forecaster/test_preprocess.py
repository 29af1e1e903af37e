import numpy as np
import pytest

from forecaster.errors import InputError
from forecaster.preprocess import (
    KINEMATIC_CHANNELS,
    angle_to_unit,
    normalise_depth,
    normalise_kinematics,
    resample,
    resize_image,
    unit_to_angle,
)


def test_channel_order_is_the_released_codes():
    assert len(KINEMATIC_CHANNELS) == 19
    assert KINEMATIC_CHANNELS[0] == "Thigh_Angle"
    assert KINEMATIC_CHANNELS[1:4] == ("Left_ACC_X", "Left_ACC_Y", "Left_ACC_Z")
    assert KINEMATIC_CHANNELS[7:10] == ("Back_ACC_X", "Back_ACC_Y", "Back_ACC_Z")
    assert KINEMATIC_CHANNELS[10] == "Left_GYRO_X" and KINEMATIC_CHANNELS[18] == "Back_GYRO_Z"


def test_angle_map_hand_values():
    # (sin(a) + 1) / 2: 0 deg -> 0.5, 90 -> 1, -90 -> 0, 30 -> 0.75, -30 -> 0.25
    np.testing.assert_allclose(angle_to_unit([0, 90, -90, 30, -30]), [0.5, 1, 0, 0.75, 0.25])
    np.testing.assert_allclose(unit_to_angle([0.5, 0.75, 0.25, 1.0]), [0, 30, -30, 90])
    a = np.linspace(-80, 80, 33)
    np.testing.assert_allclose(unit_to_angle(angle_to_unit(a)), a, atol=1e-9)
    assert unit_to_angle(1.2) == 90.0  # clipped into the domain


def test_resample_linear_ramp_is_exact():
    ramp = np.linspace(3.0, 7.0, 137)
    np.testing.assert_allclose(resample(ramp), np.linspace(3.0, 7.0, 100), atol=1e-12)
    assert resample(np.array([2.5])).tolist() == [2.5] * 100


def test_kinematics_scaling_uses_sensor_full_ranges():
    k = np.zeros((19, 50))
    k[0] = 30.0  # deg
    k[1:10] = 8.0  # g -> 8 / 16 = 0.5
    k[10:19] = -1000.0  # deg/s -> -1000 / 2000 = -0.5
    n = normalise_kinematics(k)
    assert n.shape == (19, 100) and n.dtype == np.float32
    np.testing.assert_allclose(n[0], 0.75, atol=1e-6)
    np.testing.assert_allclose(n[1:10], 0.5)
    np.testing.assert_allclose(n[10:], -0.5)
    with pytest.raises(InputError, match=r"\(19, T\)"):
        normalise_kinematics(np.zeros((18, 50)))


def test_depth_is_clipped_to_5_m_and_scaled():
    d = np.full((30, 40), 2.5, np.float32)
    d[:, :20] = 9.0  # beyond 5 m -> 1.0
    n = normalise_depth(d, (224, 224))
    assert n.shape == (224, 224)
    assert n[:, :100].max() == pytest.approx(1.0) and n[:, 130:].min() == pytest.approx(0.5)
    # a constant image stays constant under bilinear resizing
    np.testing.assert_allclose(normalise_depth(np.full((5, 7), 1.0), (224, 224)), 0.2, atol=1e-7)


def test_resize_keeps_a_horizontal_ramp_linear():
    # bilinear with align_corners=False of a linear ramp is linear inside the border pixels
    img = np.tile(np.arange(8, dtype=np.float32), (4, 1))
    r = resize_image(img, (4, 16))
    np.testing.assert_allclose(np.diff(r[0, 1:-1]), 0.5, atol=1e-6)
