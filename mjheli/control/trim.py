"""Trim: the inputs, attitude and rotor states that hold the helicopter in steady flight, hovering,
flying straight, climbing or turning, anywhere in its envelope (docs/model.md sections 4-10, 19)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from mjheli.errors import InputError, TrimError
from mjheli.physics.frames import body_to_earth, transposed
from mjheli.physics.helicopter import rotor_step
from mjheli.physics.params import R50, Params
from mjheli.physics.state import (
    INPUT_NAMES,
    N_STATES,
    PHI,
    PSI,
    RATES,
    ROTOR_STATES,
    STATE_NAMES,
    THETA,
    U_COL,
    U_PED,
    VELOCITY,
    U,
    checked_number,
    checked_vector,
    optional_states,
)
from mjheli.plants.reference import ReferenceModel

# Trimmed quantities: the four inputs, roll, pitch and the flybar's resting flap (and the rotor
# states that the parameter file flies, `optional_states`).
_UNKNOWNS = ("u_lat", "u_long", "u_col", "u_ped", "phi", "theta", "beta_CR1s", "beta_CR1c")
_BALANCED = slice(U, None)  # body accelerations, Euler rates, rate derivatives, rotor states
_PHI, _THETA = 4, 5  # where roll and pitch sit among the unknowns
MAX_SWEEP = 1000  # speeds in one sweep (a trim takes about 20 ms)


class TrimResult(NamedTuple):
    inputs: np.ndarray  # (4,) u_lat, u_long, u_col, u_ped
    state: np.ndarray  # (N_STATES,) the trimmed state at the origin, heading psi = 0
    residual: float  # max |d/dt| of velocity, attitude (psi' less the turn rate), rates and rotor states at the trim
    power: float  # W, the main rotor's: -Q Omega, Q its drag torque (docs/model.md 5)
    thrust: float  # N, the main rotor's T
    induced_velocity: float  # m/s, the main rotor's v_i
    speed: float  # m/s, horizontal airspeed V
    climb: float  # m/s, rate of climb W through the air, up positive
    turn_rate: float  # rad/s, heading rate psi'
    sideslip: float  # rad, beta
    wind: np.ndarray  # (3,) m/s NED, the steady wind of the trim


class Flight(NamedTuple):
    """A steady flight (docs/model.md 19): horizontal airspeed [m/s], climb [m/s, up], heading rate
    [rad/s], sideslip [rad] and the steady wind [m/s, NED]."""

    speed: float = 0.0
    climb: float = 0.0
    turn_rate: float = 0.0
    sideslip: float = 0.0
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def describe(self) -> str:
        """The flight in words, for messages: 'V = 12 m/s, climb 0 m/s, turn 0 rad/s'."""
        text = f"V = {self.speed:g} m/s, climb {self.climb:g} m/s, turn rate {self.turn_rate:g} rad/s"
        if self.sideslip:
            text += f", sideslip {self.sideslip:g} rad"
        if any(self.wind):
            text += f", wind ({', '.join(f'{w:g}' for w in self.wind)}) m/s NED"
        return text


def checked_flight(speed=0.0, climb=0.0, turn_rate=0.0, sideslip=0.0, wind=None) -> Flight:
    """`trim`'s flight: finite numbers (the wind three, NED), the speed at least 0 and the sideslip
    within +-pi/2, or an InputError naming the argument."""
    numbers = [checked_number(value, name) for name, value in
               (("speed [m/s]", speed), ("climb [m/s]", climb), ("turn_rate [rad/s]", turn_rate), ("sideslip [rad]", sideslip))]
    if numbers[0] < 0.0:
        raise InputError(f"speed is the size of the horizontal airspeed, at least 0 m/s, got {numbers[0]:g}")
    if not abs(numbers[3]) < math.pi / 2:
        raise InputError(f"sideslip must lie within +-pi/2 rad, got {numbers[3]:g}")
    winds = (0.0, 0.0, 0.0) if wind is None else tuple(checked_vector(wind, ("wind_n", "wind_e", "wind_d"), "wind").tolist())
    return Flight(*numbers, winds)


def turn_rates(phi: float, theta: float, turn_rate: float) -> tuple[float, float, float]:
    """Body rates (p, q, r) of a steady turn, heading rate psi' with phi' = theta' = 0: the Euler
    kinematics (4.26) inverted, p = -sin(theta) psi', q = sin(phi) cos(theta) psi', r = cos(phi) cos(theta) psi'."""
    return -math.sin(theta) * turn_rate, math.sin(phi) * math.cos(theta) * turn_rate, math.cos(phi) * math.cos(theta) * turn_rate


def _earth_to_body(phi: float, theta: float) -> np.ndarray:
    """R_bs at heading 0 (section 1), as a 3x3 matrix."""
    return np.array(transposed(body_to_earth(phi, theta, 0.0))).reshape(3, 3)


def air_velocity(flight: Flight, phi: float, theta: float) -> np.ndarray:
    """The body's velocity through the air, FRD, at heading 0 (docs/model.md 19): NED
    (V cos chi, V sin chi, -W) turned into the body, with the track chi that gives the sideslip,
    sin(beta) = v_a / sqrt(V^2 + W^2). At V = 0 the path is vertical and beta is not imposed."""
    V, W = flight.speed, flight.climb
    to_body = _earth_to_body(phi, theta)
    if V == 0.0:
        return to_body @ np.array([0.0, 0.0, -W])
    # v_a = a cos chi + b sin chi - W cos(theta) sin(phi), row 2 of R_bs at psi = 0, set to sqrt(V^2 + W^2) sin(beta)
    a, b = V * math.sin(theta) * math.sin(phi), V * math.cos(phi)
    c = math.hypot(V, W) * math.sin(flight.sideslip) + W * math.cos(theta) * math.sin(phi)
    reach = math.hypot(a, b)
    if not abs(c) <= reach:
        raise TrimError(f"no flight path at heading 0 has this sideslip at roll {phi:.4g} rad: fly faster or climb less steeply")
    chi = math.atan2(b, a) - math.acos(c / reach)  # of the two roots, the one nearer the nose
    return to_body @ np.array([V * math.cos(chi), V * math.sin(chi), -W])


def trim(params: Params = R50, *, speed: float = 0.0, climb: float = 0.0, turn_rate: float = 0.0, sideslip: float = 0.0,
         wind=None, tolerance: float = 1e-12) -> TrimResult:
    """Steady flight at horizontal airspeed `speed` [m/s], rate of climb `climb` [m/s, up], heading
    rate `turn_rate` [rad/s] and sideslip `sideslip` [rad] in a steady `wind` [m/s, NED; default
    still air], at heading 0 (docs/model.md section 19 defines each); the defaults are hover.

    Solves the unknowns of `_UNKNOWNS` (with the optional rotor states) so that every derivative
    but the position's vanishes, psi' less the turn rate included: the sideslip is given, so a
    turn at sideslip 0 is coordinated and its bank is an unknown like the pitch. In hover the tail
    rotor pushes left, so the trim rolls slightly right and tilts the rotor disc against it; the
    collective lands on the report's 0.1026 rad.

    Every failure is a TrimError that names the helicopter (`params.label`) and the flight: an
    input that the trim needs beyond its actuator range (`params.input_limits`), with its value and
    the limit, or a search that does not converge.
    """
    flight = checked_flight(speed, climb, turn_rate, sideslip, wind)
    model = ReferenceModel(params)
    in_wind = any(flight.wind)
    if in_wind:
        model.set_wind((*flight.wind, 0.0, 0.0, 0.0))
    unknowns = _UNKNOWNS + optional_states(params)
    trimmed = [STATE_NAMES.index(name) for name in unknowns[len(INPUT_NAMES):]]

    def assemble(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(state, inputs, the wind in the body) of the unknowns z; hover leaves velocity and rates exactly 0."""
        inputs = z[:4]
        state = np.zeros(N_STATES)
        state[trimmed] = z[4:]
        wind_body = _earth_to_body(z[_PHI], z[_THETA]) @ np.array(flight.wind) if in_wind else np.zeros(3)
        if flight.turn_rate:
            state[RATES] = turn_rates(z[_PHI], z[_THETA], flight.turn_rate)
        if flight.speed or flight.climb or in_wind:
            state[VELOCITY] = air_velocity(flight, z[_PHI], z[_THETA]) + wind_body  # over the earth
        return state, inputs, wind_body

    def residual(z: np.ndarray) -> np.ndarray:
        state, inputs, wind_body = assemble(z)
        derivatives = model.derivatives(state, inputs)
        if flight.turn_rate:
            derivatives[PSI] -= flight.turn_rate
            # the wind turns with the heading in the body: the velocity through the air is what holds still
            derivatives[VELOCITY] += np.cross(state[RATES], wind_body)
        return derivatives[_BALANCED]

    start = np.zeros(len(unknowns))
    start[U_COL] = 0.1
    if params.blade_element_tail_rotor:  # its still-air thrust grows like pitch^2: no slope at 0
        start[U_PED] = 0.1 * params.u_ped_max
    hover = flight == Flight()
    failed = f"no hover trim exists for {params.label}" if hover else f"no trim exists for {params.label} at {flight.describe()}"
    try:  # a search that fails overflows on its way, quietly: the residual check below judges where it ended
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            solution = least_squares(residual, start, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
            worst = float(np.max(np.abs(residual(solution.x))))
    except (ValueError, ArithmeticError) as error:  # scipy's on non-finite residuals; the rotor model's own
        if isinstance(error, TrimError):
            raise TrimError(f"{failed}: {error}") from None
        raise TrimError(f"{failed}: the trim search failed ({error}); check the mass, air density and rotor "
                        "parameters of the file") from None
    state, inputs, _ = assemble(solution.x)
    if not worst < tolerance:
        values = ", ".join(f"{name} = {value:.6g}" for name, value in zip(INPUT_NAMES, inputs))
        raise TrimError(f"{failed}: {'hover ' if hover else ''}trim did not converge: largest derivative {worst:.3g} ({values})")
    for name, value, (lower, upper) in zip(INPUT_NAMES, inputs, params.input_limits):
        if not lower <= value <= upper:
            if hover:
                raise TrimError(
                    f"{failed}: this helicopter cannot hover: trim needs {name} = {value:.6g}, outside its actuator range "
                    f"[{lower:g}, {upper:g}] (check the mass, air density and rotor parameters of the file)"
                )
            raise TrimError(f"{failed}: trim needs {name} = {value:.6g}, beyond its {'upper' if value > upper else 'lower'} "
                            f"limit {upper if value > upper else lower:g} (actuator range [{lower:g}, {upper:g}])")
    return _result(params, flight, state, inputs, worst)


def _result(params: Params, flight: Flight, state: np.ndarray, inputs: np.ndarray, residual: float) -> TrimResult:
    """The TrimResult of a trimmed state: the main rotor's thrust, inflow and power there."""
    wind_body = _earth_to_body(state[PHI], state[THETA]) @ np.array(flight.wind)
    air = (*(state[VELOCITY] - wind_body), *state[RATES])  # a steady wind has no angular velocity
    rotor = rotor_step(params, (*state[VELOCITY], *state[RATES]), state[ROTOR_STATES], inputs, air=air).rotor
    return TrimResult(inputs=inputs, state=state, residual=residual, power=-rotor.Q * params.Omega, thrust=rotor.main_rotor.T,
                      induced_velocity=rotor.main_rotor.v_i, speed=flight.speed, climb=flight.climb, turn_rate=flight.turn_rate,
                      sideslip=flight.sideslip, wind=np.array(flight.wind))


class TrimSweep(NamedTuple):
    trims: list[TrimResult]  # one per speed, in order, up to the first that cannot trim
    failure: TrimError | None  # why the sweep stopped at the next speed; None where every speed trimmed


def trim_sweep(params: Params, speeds, *, climb: float = 0.0, turn_rate: float = 0.0, sideslip: float = 0.0,
               wind=None) -> TrimSweep:
    """`trim` at each of `speeds` [m/s] in turn with the same climb, turn, sideslip and wind, stopping
    at the first speed that cannot trim (its TrimError is the sweep's `failure`)."""
    trims = []
    for speed in speeds:
        try:
            trims.append(trim(params, speed=float(speed), climb=climb, turn_rate=turn_rate, sideslip=sideslip, wind=wind))
        except TrimError as error:
            return TrimSweep(trims, error)
    return TrimSweep(trims, None)


def sweep_speeds(start: float, stop: float, step: float) -> np.ndarray:
    """The speeds start, start + step, ... up to stop (included where it falls on a step, to 1e-9 of a
    step) [m/s]; an InputError unless 0 <= start <= stop and step > 0, and at most MAX_SWEEP speeds."""
    if not 0.0 <= start <= stop:
        raise InputError(f"the speeds must run from a start of at least 0 m/s up to a stop not below it, got {start:g} to {stop:g}")
    if not step > 0.0:
        raise InputError(f"the speed step must be positive, got {step:g}")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > MAX_SWEEP:
        raise InputError(f"{start:g} to {stop:g} m/s in steps of {step:g} is {count} speeds, more than {MAX_SWEEP}: take a larger step")
    return start + step * np.arange(count)

