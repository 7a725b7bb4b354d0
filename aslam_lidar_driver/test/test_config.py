"""Driver configuration: parameter checks, sector layout, pulse-rate limits."""

import pytest

from aslam_common.params import ParameterError, from_values
from aslam_lidar_driver.core.config import DriverConfig
from aslam_usp.services import SectorFunction

MEASURE, BLANK = SectorFunction.NORMAL_MEASUREMENT, SectorFunction.NO_MEASUREMENT


def checked(**values):
    """Return DriverConfig built as the node builds it (types, ranges, validate())."""
    return from_values(DriverConfig, values)


def test_defaults_are_a_valid_full_circle():
    cfg = checked()
    (sector,) = cfg.device_sectors()
    assert (sector.function, sector.start_ticks, sector.stop_ticks, sector.n_points) == (
        MEASURE, 8, 0, 720)
    assert cfg.mean_pulse_hz == 7200 and cfg.max_pulse_hz == 7200
    assert (cfg.host, cfg.port, cfg.frame_id) == ('192.168.1.10', 49152, 'laser')


@pytest.mark.parametrize('kwargs, parameter', [
    ({'port': 0}, 'port'),
    ({'port': 70000}, 'port'),
    ({'motor_hz': 4}, 'motor_hz'),
    ({'motor_hz': 21}, 'motor_hz'),
    ({'sensor_id': 0}, 'sensor_id'),
    ({'host': ' '}, 'host'),
    ({'frame_id': ''}, 'frame_id'),
    ({'angle_step_deg': 0.3}, 'angle_step_deg'),
    ({'angle_step_deg': 0.0625}, 'angle_step_deg'),
    ({'angle_step_deg': 0.875}, 'angle_step_deg'),  # 14 ticks do not divide 5760
    ({'angle_step_deg': 2.0}, 'angle_step_deg'),
    ({'angle_step_deg': 0.125, 'motor_hz': 10}, 'angle_step_deg'),  # max pulse 28.8 kHz
    ({'motor_hz': 20}, 'angle_step_deg'),  # mean pulse 14.4 kHz on a full circle
    ({'motor_hz': 20, 'sectors_deg': (-140.0, 140.0)}, 'sectors_deg'),  # mean 11.2 kHz
    ({'sectors_deg': (0.0,)}, 'sectors_deg'),
    ({'sectors_deg': (10.0, 5.0)}, 'sectors_deg'),
    ({'sectors_deg': (0.1, 5.0)}, 'sectors_deg'),
    ({'sectors_deg': (-10.0, 10.0, 5.0, 20.0)}, 'sectors_deg'),
    ({'sectors_deg': (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)}, 'sectors_deg'),
    ({'range_min_m': 5.0, 'range_max_m': 4.0}, 'range_min_m'),
    ({'range_max_m': 300.0}, 'range_max_m'),
    ({'reply_timeout_s': 0.0}, 'reply_timeout_s'),
    ({'connect_timeout_s': float('nan')}, 'connect_timeout_s'),
    ({'reconnect_backoff_s': 2.0, 'reconnect_backoff_max_s': 1.0}, 'reconnect_backoff_max_s'),
])
def test_bad_values_name_their_parameter(kwargs, parameter):
    with pytest.raises(ParameterError) as info:
        checked(**kwargs)
    assert info.value.name == parameter
    assert repr(parameter) in str(info.value)


def test_pulse_limits_allow_the_documented_corners():
    # active area = points x step (the device counts stop - start + step) <= 270 deg
    checked(motor_hz=5, angle_step_deg=0.125, sectors_deg=(-135.0, 134.875))
    checked(motor_hz=10, angle_step_deg=0.25, sectors_deg=(-135.0, 134.75))
    checked(motor_hz=20, angle_step_deg=0.5, sectors_deg=(-135.0, 134.5))
    for hz, step, sectors in ((5, 0.125, (-135.0, 135.0)), (10, 0.25, (-135.0, 135.0)),
                              (5, 0.125, ())):
        with pytest.raises(ParameterError):
            checked(motor_hz=hz, angle_step_deg=step, sectors_deg=sectors)


def test_front_sector_becomes_blank_plus_measuring_device_sectors():
    cfg = checked(sectors_deg=(-135.0, 135.0))
    assert [(s.function, s.start_ticks, s.stop_ticks, s.n_points)
            for s in cfg.device_sectors()] == [
        (BLANK, 5048, 712, 0),        # 315.5 .. 44.5 deg (behind the robot), wraps over 0
        (MEASURE, 720, 5040, 541)]    # device 45 .. 315 deg = laser +135 .. -135 deg


def test_sector_behind_the_robot_wraps_over_device_zero():
    cfg = checked(sectors_deg=(170.0, 190.0))
    assert [(s.function, s.start_ticks, s.stop_ticks) for s in cfg.device_sectors()] == [
        (MEASURE, 5600, 160), (BLANK, 168, 5592)]


def test_two_sectors_and_inverted_mounting():
    cfg = checked(sectors_deg=(-90.0, -10.0, 10.0, 90.0))
    sectors = cfg.device_sectors()
    assert [s.function for s in sectors] == [BLANK, MEASURE, BLANK, MEASURE]
    assert sum(s.n_points for s in sectors) == 2 * 161
    inverted = checked(sectors_deg=(-90.0, -10.0), inverted=True)
    measuring = [s for s in inverted.device_sectors() if s.function == MEASURE]
    assert [(s.start_ticks, s.stop_ticks) for s in measuring] == [(1440, 2720)]
