"""The paper's hardware, as defaults: command limits of the platform and the servos, and the
sensor noise of a realistic platform. Used by scenarios (limits), the realistic simulation
setting (noise) and the excitation of identification logs (both)."""

from __future__ import annotations

# Default command limits, from the paper's hardware (section 7) and the makers' specifications:
# - DJI Matrice 600 Pro: maximum horizontal speed 18 m/s without wind (the paper, section 7, and
#   DJI's specification: 65 km/h); maximum ascent speed 5 m/s, maximum descent speed 3 m/s and
#   maximum yaw angular velocity 150 deg/s = 2.618 rad/s (DJI's specification). v_f and v_l are
#   limited separately to 18 m/s each (the limits are per channel, a box).
# - Dynamixel MX-106 (the arm joints): no-load speed 45 rpm at 12 V = 45 * 2 pi / 60 = 4.71 rad/s
#   (ROBOTIS e-manual); every joint of an n-joint arm gets that limit.
PLATFORM_LOWER = (-18.0, -18.0, -3.0, -2.618)
PLATFORM_UPPER = (18.0, 18.0, 5.0, 2.618)
JOINT_SPEED = 4.71


def default_limits(n: int = 7) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(lower, upper) command limits for a platform with n - 4 arm joints (see the sources
    above)."""
    joints = n - len(PLATFORM_LOWER)
    return PLATFORM_LOWER + (-JOINT_SPEED,) * joints, PLATFORM_UPPER + (JOINT_SPEED,) * joints


def sensor_noise(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Standard deviations of white noise on the measured (q, mu) of a platform with n - 4 joints:
    platform position 3 cm / 5 cm vertical, like an RTK-less GNSS/INS fusion; yaw 0.01 rad; joints
    0.002 rad (the MX-106 encoder resolution is 0.0015 rad); platform velocities 0.05 m/s, yaw rate
    0.02 rad/s, joint rates 0.05 rad/s."""
    joints = n - 4
    return (0.03, 0.03, 0.05, 0.01) + (0.002,) * joints, (0.05, 0.05, 0.05, 0.02) + (0.05,) * joints


JOINT_RATE_QUANTUM = 0.048  # rad/s: the quantisation of the servos' rate readings in real logs
