"""Trim anywhere in the envelope (docs/model.md section 19): straight, climbing and turning flight,
against closed forms; `mjheli trim`; linearisation and modes at a trim."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from mjheli import cli
from mjheli.control.linear import linearise, modes_across_speed
from mjheli.control.trim import sweep_speeds, trim, trim_sweep
from mjheli.errors import InputError, TrimError
from mjheli.physics.helicopter import rotor_step
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import PHI, RATES, ROTOR_STATES, THETA, U_COL, VELOCITY

FLIGHT = load_params(MODEL_DIR / "r50-flight.toml")
SPEEDS = sweep_speeds(0.0, 20.0, 1.0)

# The hover trim and linearisation of r50.toml as the code before the envelope gave them (commit
# 8893268): float.hex of the inputs and of phi, and sha256 of A and B (their bytes, A then B).
TODAY_HOVER_INPUTS = ("0x1.7faba84800000p-118", "0x1.1b30e07400000p-117", "0x1.a441516d9df6bp-4", "-0x1.600cbc0549606p-53")
TODAY_HOVER_PHI = "0x1.9b7ec829ac072p-8"
# (r50-flight.toml's physics has changed since: its rotor torque is the power's, docs/model.md 20.)
TODAY_LINEAR_SHA256 = "6a793c66d9ab7129343c4aec4605e2bcff88368d76b4f01a95d86e2cd679dbba"


@pytest.fixture(scope="module")
def sweeps():
    """The trims over 0:20:1 m/s of both files (about 20 ms each)."""
    return {name: trim_sweep(params, SPEEDS) for name, params in (("r50.toml", R50), ("r50-flight.toml", FLIGHT))}


def test_hover_is_todays_trim_bit_for_bit():
    hover = trim(R50)
    assert [value.hex() for value in hover.inputs] == list(TODAY_HOVER_INPUTS)
    assert hover.state[PHI].hex() == TODAY_HOVER_PHI
    explicit = trim(R50, speed=0.0, climb=0.0, turn_rate=0.0, sideslip=0.0, wind=None)
    assert np.array_equal(explicit.inputs, hover.inputs) and np.array_equal(explicit.state, hover.state)
    assert explicit.residual == hover.residual


def test_hover_power_thrust_and_inflow():
    """Hover: T = m g cos(phi) (tests/test_trim.py), v_i = sqrt(T / (2 rho A)) (6.2 with no motion),
    power = (A_Q T^1.5 + B_Q) Omega (5.24)."""
    hover = trim(R50)
    assert hover.thrust == pytest.approx(R50.m * R50.g * math.cos(hover.state[PHI]), rel=1e-9)
    assert hover.induced_velocity == pytest.approx(math.sqrt(hover.thrust / (2 * R50.rho * math.pi * R50.R**2)), rel=1e-9)
    assert hover.power == pytest.approx((R50.A_Q * hover.thrust**1.5 + R50.B_Q) * R50.Omega, rel=1e-12)
    assert (hover.speed, hover.climb, hover.turn_rate, hover.sideslip) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("name", ["r50.toml", "r50-flight.toml"])
def test_residual_below_1e_10_over_the_sweep(sweeps, name):
    sweep = sweeps[name]
    assert sweep.failure is None and len(sweep.trims) == len(SPEEDS)
    assert max(t.residual for t in sweep.trims) < 1e-10
    assert [t.speed for t in sweep.trims] == SPEEDS.tolist()


def test_nose_down_pitch_grows_with_speed_on_the_flight_file(sweeps):
    """r50-flight.toml's fuselage drag (15.5) is balanced by the thrust's forward tilt: the nose goes
    down further at every speed, by about atan(rho/2 S_fx V^2 / m g) at 20 m/s. r50.toml has no
    fuselage drag, and its thrust stays upright: no pitch at any speed (to 1e-12 rad)."""
    pitch = np.array([t.state[THETA] for t in sweeps["r50-flight.toml"].trims])
    assert np.all(np.diff(pitch[3:]) < 0.0)
    drag = 0.5 * FLIGHT.rho * FLIGHT.S_fx * 20.0**2
    assert -pitch[-1] == pytest.approx(math.atan(drag / (FLIGHT.m * FLIGHT.g)), rel=0.1)
    assert max(abs(t.state[THETA]) for t in sweeps["r50.toml"].trims) < 1e-12


@pytest.mark.parametrize("name", ["r50.toml", "r50-flight.toml"])
def test_induced_velocity_at_speed_is_glauerts(sweeps, name):
    """(6.2) is Glauert's v_i = v_h^2 / V' with V'^2 = V^2 + 2 V v_i sin(alpha) + v_i^2, alpha the disc's
    nose-down incidence. So v_i V / v_h^2 = 1 - lambda sin(alpha) - lambda^2 / 2 + ..., lambda = v_h^2 / V^2:
    within lambda^2 of 1 - lambda sin(alpha), twice the first neglected term. alpha is 0 on r50.toml (no
    drag) and atan(D / m g) with the fuselage drag D = rho/2 S_fx V^2 on the flight file."""
    params = R50 if name == "r50.toml" else FLIGHT
    for t in sweeps[name].trims[15:]:
        v_h2 = t.thrust / (2 * params.rho * math.pi * params.R**2)
        lam = v_h2 / t.speed**2
        alpha = math.atan(0.5 * params.rho * params.S_fx * t.speed**2 / (params.m * params.g))
        assert abs(t.induced_velocity * t.speed / v_h2 - (1 - lam * math.sin(alpha))) <= lam**2


@pytest.mark.parametrize(("speed", "turn_rate"), [(5.0, 0.2), (10.0, 0.3), (15.0, 0.5), (20.0, -0.4)])
def test_coordinated_turn_banks_by_the_centripetal_balance(speed, turn_rate):
    """At sideslip 0 the resultant of thrust and the body's side force Y (the tail rotor's T_TR and the
    thrust's tilt T sin beta_1s) balances weight and the centripetal m V psi'. With r50.toml's upright
    body (theta = 0) that gives exactly tan(phi - Delta) = V psi' / g, Delta = asin(-Y / (m sqrt(g^2 +
    (V psi')^2))); tan(phi) = V psi' / g itself holds to within |Delta|, 6.3 mrad in hover."""
    t = trim(R50, speed=speed, turn_rate=turn_rate)
    rotor = rotor_step(R50, (*t.state[VELOCITY], *t.state[RATES]), t.state[ROTOR_STATES], t.inputs).rotor
    side = rotor.T_TR + rotor.main_rotor.T * math.sin(rotor.main_rotor.beta_1s)
    centripetal = speed * turn_rate
    shift = math.asin(-side / (R50.m * math.hypot(R50.g, centripetal)))
    assert t.state[PHI] - shift == pytest.approx(math.atan(centripetal / R50.g), abs=1e-9)
    assert 0.006 < abs(shift) < 0.01  # the tail rotor's push, growing with the load factor (Q ~ T^1.5, section 5)
    assert t.residual < 1e-10 and abs(t.state[THETA]) < 1e-5  # upright: its cos(theta) terms are below 1e-10


def test_a_turn_holds_its_heading_rate():
    """The model's own psi' at the trim is the turn rate asked for, and phi', theta' vanish."""
    t = trim(FLIGHT, speed=12.0, turn_rate=0.3)
    from mjheli.plants.reference import ReferenceModel

    d = ReferenceModel(FLIGHT).derivatives(t.state, t.inputs)
    assert d[8] == pytest.approx(0.3, abs=1e-12) and abs(d[6]) < 1e-12 and abs(d[7]) < 1e-12


@pytest.mark.parametrize("params", [R50, FLIGHT], ids=["r50", "r50-flight"])
def test_climb_trims_and_needs_more_collective(params):
    hover, climbing = trim(params), trim(params, climb=2.0)
    fast = trim(params, speed=10.0, climb=2.0)
    assert climbing.inputs[U_COL] > hover.inputs[U_COL] and fast.inputs[U_COL] > trim(params, speed=10.0).inputs[U_COL]
    assert max(climbing.residual, fast.residual) < 1e-10
    # body velocity: straight up at 2 m/s, i.e. NED (0, 0, -2) turned into the body
    np.testing.assert_allclose(np.linalg.norm(climbing.state[VELOCITY]), 2.0, rtol=1e-12)


def test_sideslip_is_the_side_share_of_the_airspeed():
    t = trim(R50, speed=10.0, sideslip=0.1)
    assert t.state[VELOCITY][1] == pytest.approx(10.0 * math.sin(0.1), rel=1e-12)
    assert np.linalg.norm(t.state[VELOCITY]) == pytest.approx(10.0, rel=1e-12)


def test_a_steady_wind_changes_only_the_velocity_over_the_earth():
    """Physics sees the air: a trim in a steady wind has the still-air inputs and attitude (the
    turn included), and its body velocity is the still air's plus the wind turned into the body."""
    still = trim(FLIGHT, speed=10.0, turn_rate=0.3)
    windy = trim(FLIGHT, speed=10.0, turn_rate=0.3, wind=(3.0, -2.0, 0.5))
    np.testing.assert_allclose(windy.inputs, still.inputs, atol=1e-12)
    np.testing.assert_allclose(windy.state[PHI:], still.state[PHI:], atol=1e-12)
    assert windy.power == pytest.approx(still.power, rel=1e-12)
    assert not np.allclose(windy.state[VELOCITY], still.state[VELOCITY])


def test_trim_error_names_the_saturating_input():
    """r50.toml's full collective (0.175 rad) lifts it at 8 m/s straight up but not at 10."""
    assert trim(R50, climb=8.0).inputs[U_COL] < 0.175
    with pytest.raises(TrimError, match=r"at V = 0 m/s, climb 10 m/s, turn rate 0 rad/s: trim needs u_col = 0\.179\d+, "
                                        r"beyond its upper limit 0\.175"):
        trim(R50, climb=10.0)


def test_a_sweep_stops_at_the_first_speed_that_cannot_trim():
    """r50-flight.toml's fuselage drag needs more collective with speed: full collective at 26 m/s."""
    sweep = trim_sweep(FLIGHT, sweep_speeds(20.0, 30.0, 2.0))
    assert [t.speed for t in sweep.trims] == [20.0, 22.0, 24.0]
    assert isinstance(sweep.failure, TrimError) and "V = 26 m/s" in str(sweep.failure) and "u_col" in str(sweep.failure)


@pytest.mark.parametrize(("arguments", "message"), [
    (dict(speed=-1.0), "speed is the size of the horizontal airspeed"),
    (dict(sideslip=2.0), "sideslip must lie within"),
    (dict(turn_rate=math.nan), "turn_rate"),
    (dict(wind=(1.0, 2.0)), "wind must have 3 entries"),
])
def test_bad_flights_are_refused(arguments, message):
    with pytest.raises(InputError, match=message):
        trim(R50, **arguments)


def test_sweep_speeds():
    assert sweep_speeds(0.0, 20.0, 1.0).tolist() == [float(v) for v in range(21)]
    assert sweep_speeds(0.0, 1.0, 0.3).tolist() == pytest.approx([0.0, 0.3, 0.6, 0.9])
    for arguments in ((5.0, 1.0, 1.0), (0.0, 5.0, 0.0), (-1.0, 5.0, 1.0), (0.0, 1e6, 1e-3)):
        with pytest.raises(InputError):
            sweep_speeds(*arguments)


# --- linearisation and modes at a trim -----------------------------------------------------------


@pytest.mark.parametrize("name", ["r50.toml", "r50-flight.toml"])
def test_linearise_at_hover_trim_is_the_default_linearisation_bit_for_bit(name):
    """And for the report's model, today's."""
    params = load_params(MODEL_DIR / name)
    default, at_trim = linearise(params), linearise(params, trim(params))
    assert np.array_equal(default.A, at_trim.A) and np.array_equal(default.B, at_trim.B)
    if name == "r50.toml":
        assert hashlib.sha256(default.A.tobytes() + default.B.tobytes()).hexdigest() == TODAY_LINEAR_SHA256


def test_modes_at_0_and_10_m_s():
    modes = modes_across_speed(FLIGHT, [0.0, 10.0])
    assert np.all(np.isfinite(modes))
    hover = sorted(np.linalg.eigvals(linearise(FLIGHT).A), key=lambda z: (abs(z), z.imag))
    assert np.array_equal(modes[0], np.array(hover))
    assert not np.allclose(modes[0], modes[1])  # forward flight moves the modes


# --- mjheli trim ---------------------------------------------------------------------------------


def test_cli_prints_the_table(capsys):
    assert cli.main(["trim", "--speeds", "0:10:5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == list(cli.TRIM_COLUMNS)
    assert [float(line.split()[0]) for line in lines[2:5]] == [0.0, 5.0, 10.0]
    assert float(lines[2].split()[1]) == pytest.approx(0.1026, abs=1e-4)


def test_cli_json_and_a_sweep_that_stops(capsys):
    assert cli.main(["trim", "--speeds", "0:4:2", "--climb", "10", "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["trims"] == [] and "u_col" in result["stopped"]
    assert cli.main(["trim", "--speeds", "20:30:2", "--params", str(MODEL_DIR / "r50-flight.toml")]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("stopped: no trim exists") and "V = 26 m/s" in out[-1]


@pytest.mark.parametrize(("speeds", "message"), [
    ("5:1:1", "up to a stop not below it"), ("0:5:0", "step must be positive"), ("0:5:-1", "step must be positive"),
    ("0:x:1", "cannot read 'x' as a number"), ("0:5", "expected A:B:STEP"),
])
def test_cli_bad_speeds_are_one_line_exit_2(capsys, speeds, message):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["trim", "--speeds", speeds])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mjheli trim: error: argument --speeds") and message in err[0]


def test_cli_figures(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert cli.main(["trim", "--speeds", "0:4:2", "--figures", str(tmp_path / "figures")]) == 0
    assert (tmp_path / "figures" / "trim_curves.png").stat().st_size > 10_000
