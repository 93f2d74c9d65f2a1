"""A cascaded PID hover controller in the style of ArduPilot's traditional-helicopter stack.

The loops, outermost first (ArduPilot's AC_PosControl, AC_AttitudeControl_Heli, AC_HELI_PID):

- velocity: the body velocities u, v [m/s] against zero -> the pitch and roll angle wanted, a PI
  around the trim angles, limited to `max_tilt`;
- attitude: the angle errors (and the heading error against psi = 0) -> Euler rates wanted through
  ArduPilot's square-root shaping (`sqrt_controller`: linear near zero, constant deceleration
  `max_angular_acceleration` farther out), each limited to `max_rate`, turned into the body rates
  p, q, r wanted (the kinematics of (4.26) inverted);
- rate: the body-rate errors -> cyclic and pedal, a PID with ArduPilot's feed-forward on the wanted
  rate, around the trim inputs;
- vertical speed: w [m/s] against zero -> collective, a PI around the trim collective.

Every integrator stops while its output is saturated in the direction the error pushes and is
clamped to its `i_max` (ArduPilot's anti-windup). Position is not controlled, as in the report.

Signs (the linearisation of models/r50.toml at hover, `mjheli.control.linear.linearise`, B matrix):
+u_lat gives +p' (11.9 rad/s^2 per rad), +u_long +q' (3.8), +u_col -w' (-127 m/s^2 per rad: up),
+u_ped +r' (0.27 rad/s^2 per N). So each rate loop's output has the sign of its rate error, the
collective the sign of w's, and a forward u is braked with the nose up (+theta), a rightward v with
the left side down (-phi): u' = -g theta, v' = +g phi near hover.

Tuning (scripts/tune_pid.py, which prints the numbers below): on the linearisation, each rate loop
gets Kp = 1/|G(j w_c)| at its crossover w_c (G the rate's response to its input), Ki = Kp w_c / 5
and FF = 1/|G(j w_a)| at the attitude loop's bandwidth w_a; the attitude loop's P is w_a, a factor
4 below the roll/pitch rate crossover; the velocity loop's P is w_v / g with w_v another factor 4
below w_a; the vertical-speed loop's P is 1/|G_w(j w_z)|. The script checks each rate loop's phase
margin on the 20 ms zero-order-hold model and flies Table 11.5 on the reference plant.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjheli.control.design import SAMPLE_TIME
from mjheli.control.trim import trim
from mjheli.physics.frames import wrapped_angle
from mjheli.physics.params import R50, Params
from mjheli.physics.state import PHI, THETA


@dataclasses.dataclass(frozen=True)
class LoopGains:
    """One PID: output = ff * wanted + kp * e + ki * integral(e) + kd * e', in the output's unit per
    the error's (e.g. rad of cyclic per rad/s of rate error); |ki * integral| <= i_max [output unit]."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    ff: float = 0.0
    i_max: float = math.inf


@dataclasses.dataclass(frozen=True)
class PIDTuning:
    """The gains and limits of CascadedPID. The gains are those scripts/tune_pid.py prints for models/r50.toml;
    The limits are chosen, not tuned: each i_max about half the input's room on one side of trim
    (0.1 of 0.175 rad cyclic, 0.05 rad collective, 20 of 52 N pedal; Table 9.1), a 20 deg tilt,
    2 rad/s and 4 rad/s^2 for the attitude shaping."""

    roll_rate: LoopGains = LoopGains(kp=0.1759, ki=0.2815, ff=0.1192, i_max=0.1)  # rad u_lat per rad/s of p
    pitch_rate: LoopGains = LoopGains(kp=0.4499, ki=0.7198, ff=0.0999, i_max=0.1)  # rad u_long per rad/s of q
    yaw_rate: LoopGains = LoopGains(kp=18.3625, ki=18.3625, ff=7.345, i_max=20.0)  # N u_ped per rad/s of r
    vertical_speed: LoopGains = LoopGains(kp=0.0166, ki=0.0066, i_max=0.05)  # rad u_col per m/s of w
    velocity: LoopGains = LoopGains(kp=0.051, ki=0.0051, i_max=0.1)  # rad of tilt per m/s of u or v
    angle_p: float = 2.0  # 1/s: Euler rate wanted per rad of angle error (roll, pitch)
    heading_p: float = 1.25  # 1/s: heading rate wanted per rad of heading error
    max_angular_acceleration: float = 4.0  # rad/s^2: where the square-root shaping takes over
    max_rate: float = 2.0  # rad/s: the largest Euler rate the attitude loop asks for
    max_tilt: float = 0.35  # rad: the largest pitch or roll offset from trim the velocity loop asks for


def sqrt_controller(error: float, p: float, max_acceleration: float, max_rate: float) -> float:
    """ArduPilot's sqrt_controller: p * error near zero, beyond error = a / p^2 the rate that stops
    at constant deceleration a, sign(e) sqrt(2 a (|e| - a / (2 p^2))) (continuous with its slope);
    limited to +-max_rate."""
    linear_distance = max_acceleration / p**2
    if abs(error) <= linear_distance:
        rate = p * error
    else:
        rate = math.copysign(math.sqrt(2.0 * max_acceleration * (abs(error) - linear_distance / 2.0)), error)
    return min(max(rate, -max_rate), max_rate)


class PID:
    """One loop of LoopGains with its integrator and last error; output relative to an operating point,
    within [lower, upper] of the same reference."""

    def __init__(self, gains: LoopGains, lower: float, upper: float, dt: float):
        self.gains, self.lower, self.upper, self.dt = gains, lower, upper, dt
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0  # ki * integral(e) [output unit]
        self.last_error: float | None = None

    def step(self, error: float, wanted: float = 0.0) -> float:
        """The output for this sample's `error` and the `wanted` value the feed-forward acts on."""
        g = self.gains
        derivative = 0.0 if self.last_error is None else (error - self.last_error) / self.dt
        self.last_error = error
        output = g.ff * wanted + g.kp * error + self.integral + g.kd * derivative
        pushing_out = (output >= self.upper and error > 0.0) or (output <= self.lower and error < 0.0)
        if not pushing_out:  # anti-windup: no integration that drives a saturated output further out
            self.integral = min(max(self.integral + g.ki * error * self.dt, -g.i_max), g.i_max)
        return output


class CascadedPID:
    """The cascaded PID hover controller (`mjheli.control.interface.Controller`): hover at rest with
    psi = 0 around the hover trim of `params`."""

    name = "pid"
    sample_time = SAMPLE_TIME

    def __init__(self, params: Params = R50, tuning: PIDTuning = PIDTuning()):
        self.tuning = tuning
        operating = trim(params)
        self.trim_inputs = operating.inputs.copy()
        self.trim_roll, self.trim_pitch = float(operating.state[PHI]), float(operating.state[THETA])
        room = params.input_limits - self.trim_inputs[:, None]  # each input's range around trim
        t, dt = tuning, SAMPLE_TIME
        self.roll_rate = PID(t.roll_rate, *room[0], dt)
        self.pitch_rate = PID(t.pitch_rate, *room[1], dt)
        self.vertical_speed = PID(t.vertical_speed, *room[2], dt)
        self.yaw_rate = PID(t.yaw_rate, *room[3], dt)
        self.forward_speed = PID(t.velocity, -t.max_tilt, t.max_tilt, dt)
        self.side_speed = PID(t.velocity, -t.max_tilt, t.max_tilt, dt)
        self.loops = (self.roll_rate, self.pitch_rate, self.vertical_speed, self.yaw_rate, self.forward_speed, self.side_speed)

    def reset(self) -> None:
        for loop in self.loops:
            loop.reset()

    def update(self, t: float, observation) -> np.ndarray:
        _, _, _, u, v, w, phi, theta, psi, p, q, r = np.asarray(observation, dtype=float)
        tune = self.tuning
        # velocity -> attitude wanted: nose up brakes a forward u, left side down a rightward v
        roll_wanted = self.trim_roll + min(max(self.side_speed.step(-v), -tune.max_tilt), tune.max_tilt)
        pitch_wanted = self.trim_pitch + min(max(self.forward_speed.step(u), -tune.max_tilt), tune.max_tilt)
        # attitude -> Euler rates wanted -> body rates wanted (the inverse of (4.26))
        shaping = (tune.max_angular_acceleration, tune.max_rate)
        phi_dot = sqrt_controller(wrapped_angle(roll_wanted - phi), tune.angle_p, *shaping)
        theta_dot = sqrt_controller(wrapped_angle(pitch_wanted - theta), tune.angle_p, *shaping)
        psi_dot = sqrt_controller(wrapped_angle(-psi), tune.heading_p, *shaping)
        p_wanted = phi_dot - math.sin(theta) * psi_dot
        q_wanted = math.cos(phi) * theta_dot + math.sin(phi) * math.cos(theta) * psi_dot
        r_wanted = -math.sin(phi) * theta_dot + math.cos(phi) * math.cos(theta) * psi_dot
        offsets = (
            self.roll_rate.step(p_wanted - p, p_wanted),
            self.pitch_rate.step(q_wanted - q, q_wanted),
            self.vertical_speed.step(w),  # w down: more collective
            self.yaw_rate.step(r_wanted - r, r_wanted),
        )
        return self.trim_inputs + np.array(offsets)


def pid_controller(params: Params = R50) -> CascadedPID:
    """The cascaded PID for `params` with the tuned gains (PIDTuning's defaults)."""
    return CascadedPID(params)
