"""Bad arguments: every public function refuses them with an MjheliError naming the argument, and
`mjheli fly` / `scenarios` / `campaign` with one line on stderr and exit status 2, before anything
flies or is written (the reproductions of the review of issue 19)."""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest

from mjheli import cli
from mjheli.campaigns.envelope import load_envelope, parse_number
from mjheli.conditions.flight_conditions import Conditions, Turbulence, Wind
from mjheli.conditions.sensors import load_sensors
from mjheli.control.controller import HoverController
from mjheli.control.guidance import Waypoints
from mjheli.control.trim import trim
from mjheli.errors import InputError, MjheliError, NonFiniteError, ParameterError, TrimError
from mjheli.flights.batch import fly_batch
from mjheli.flights.flight import checked_duration, fly, initial_state
from mjheli.physics.params import MODEL_DIR, R50, Params, load_params
from mjheli.physics.state import MEASUREMENT_NAMES, N_STATES
from mjheli.plants.mujoco import MujocoPlant
from mjheli.plants.reference import ReferenceModel
from mjheli.recording import viewer

HUGE = "1" + "0" * 400  # a 400-digit integer: exact in Python and TOML, beyond every float


def _with(field: str, value: str) -> str:
    """models/r50.toml with one field's number replaced by the text `value`."""
    text = (MODEL_DIR / "r50.toml").read_text()
    changed = re.sub(rf"^{field} = \[[^,]+,", f"{field} = [{value},", text, count=1, flags=re.MULTILINE)
    assert changed != text
    return changed


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Bad input files by name (in a directory of their own, so that the CLI tests' working
    directories stay empty)."""
    folder = tmp_path_factory.mktemp("inputs")
    texts = {
        "huge": _with("m", HUGE),
        "heavy": _with("m", "1e6"),  # 904 rad of collective to hover
        "enormous": _with("m", "1e308"),  # non-finite residuals at the trim's first point
        "deep": "a = " + "[" * 100_000 + "]" * 100_000 + "\n",
        "huge_sensors": f'[sensors]\ngyro_noise = [{HUGE}, "rad/s/sqrt(Hz)"]\n',
        "large": "# " + "x" * (1 << 20) + "\n",
    }
    paths = {name: folder / f"{name}.toml" for name in texts}
    for name, text in texts.items():
        paths[name].write_text(text)
    paths["fifo"] = folder / "fifo"
    os.mkfifo(paths["fifo"])
    return {name: str(path) for name, path in paths.items()}


def _controller_after(measurement):
    controller = HoverController()
    controller.command(measurement)


HOVER_MEASUREMENT = [0.0] * len(MEASUREMENT_NAMES)

# (what is called, the MjheliError subclass it raises, a fragment of its one-line message)
API = {
    "Params.replace with an unknown field": (lambda f: R50.replace(foo=1), ParameterError, "cannot replace 'foo'"),
    "Params with a 400-digit mass": (lambda f: Params(**{**R50.fields(), "m": int(HUGE)}), ParameterError,
                                     "field 'm' is an integer beyond the range of a float"),
    "load_params(None)": (lambda f: load_params(None), ParameterError, "named by a path (str or os.PathLike), got None"),
    "load_params of /dev/zero": (lambda f: load_params("/dev/zero"), ParameterError, "/dev/zero: cannot read parameter file: "
                                 "not a regular file"),
    "load_params of a FIFO": (lambda f: load_params(f["fifo"]), ParameterError, "not a regular file"),
    "load_params of a 1 MiB file": (lambda f: load_params(f["large"]), ParameterError, "larger than 1 MiB"),
    "load_params nested 100,000 deep": (lambda f: load_params(f["deep"]), ParameterError, "nested too deeply"),
    "load_params with a 400-digit mass": (lambda f: load_params(f["huge"]), ParameterError, "huge.toml: field 'm' is "
                                          "an integer beyond the range of a float"),
    "load_sensors nested 100,000 deep": (lambda f: load_sensors(f["deep"]), ParameterError, "cannot read sensor file"),
    "load_sensors with a 400-digit noise": (lambda f: load_sensors(f["huge_sensors"]), ParameterError,
                                            "field 'gyro_noise' is an integer beyond the range of a float"),
    "load_envelope nested 100,000 deep": (lambda f: load_envelope(f["deep"]), InputError,
                                          "cannot read the envelope file: its arrays or tables are nested too deeply"),
    "trim of 1e6 kg": (lambda f: trim(R50.replace(m=1e6)), TrimError, f"no hover trim exists for {R50.label}, m changed: "
                       "this helicopter cannot hover: trim needs u_col = 904.63"),
    "trim of 1e308 kg": (lambda f: trim(R50.replace(m=1e308)), TrimError, f"no hover trim exists for {R50.label}, m changed: "
                         "the trim search failed (Residuals are not finite"),
    "fly for 1e308 s": (lambda f: fly(ReferenceModel(), HoverController(), initial_state({}), duration=1e308), InputError,
                        "duration must be at most 3600 s (one hour), got 1e+308 s"),
    "fly for a 400-digit duration": (lambda f: fly(ReferenceModel(), HoverController(), initial_state({}), duration=int(HUGE)),
                                     InputError, "duration [s] must be a finite number"),
    "checked_duration of text": (lambda f: checked_duration("20"), InputError, "duration [s] must be a number, got '20'"),
    "fly_batch with no starts": (lambda f: fly_batch(np.empty((0, N_STATES)), duration=0.04), InputError,
                                 "starts holds no flight"),
    "fly_batch with timestep 0": (lambda f: fly_batch(initial_state({}), duration=0.04, timestep=0), InputError,
                                  "timestep must be a positive, finite number of seconds, got 0"),
    "fly_batch recording flight 5 of 1": (lambda f: fly_batch(initial_state({}), duration=0.04, record=[5]), InputError,
                                          "record asks for flight(s) 5, but the batch's flights are 0 to 0"),
    "fly_batch recording flight -1": (lambda f: fly_batch(initial_state({}), duration=0.04, record=[-1]), InputError,
                                      "record asks for flight(s) -1"),
    "fly_batch recording a number": (lambda f: fly_batch(initial_state({}), duration=0.04, record=5), InputError,
                                     "record must be a sequence of flight numbers"),
    "ReferenceModel(timestep=0)": (lambda f: ReferenceModel(timestep=0), InputError, "timestep must be a positive"),
    "ReferenceModel(timestep=None)": (lambda f: ReferenceModel(timestep=None), InputError, "timestep [s] must be a number"),
    "ReferenceModel(timestep='0.001')": (lambda f: ReferenceModel(timestep="0.001"), InputError, "must be a number, got '0.001'"),
    "MujocoPlant(timestep=0)": (lambda f: MujocoPlant(timestep=0), InputError, "timestep must be a positive"),
    "MujocoPlant with a 400-digit timestep": (lambda f: MujocoPlant(timestep=int(HUGE)), InputError,
                                              "timestep [s] must be a finite number"),
    "parse_number('abc')": (lambda f: parse_number("abc"), InputError, "cannot read 'abc' as a number"),
    "parse_number of 400 digits": (lambda f: parse_number(HUGE), InputError, "it is 401 characters long, more than the 100"),
    "parse_number(None)": (lambda f: parse_number(None), InputError, "a number to read must be text"),
    "parse_number('  ')": (lambda f: parse_number("  "), InputError, "an empty value is not a number"),
    "viewer.address('foo')": (lambda f: viewer.address("foo"), InputError, "not a rerun viewer URL: 'foo'"),
    "viewer.address of a broken IPv6 host": (lambda f: viewer.address("rerun+http://[::1/proxy"), InputError,
                                             "not a rerun viewer URL"),
    "HoverController.update with 1e308": (lambda f: _controller_after([1e308, *HOVER_MEASUREMENT[1:]]), InputError,
                                          "measurement out of range: u = 1e+308"),
    "HoverController.update with NaN": (lambda f: _controller_after([*HOVER_MEASUREMENT[:6], math.nan]), NonFiniteError,
                                        "measurement is not finite: psi=nan"),
    "HoverController.saturate(NaN)": (lambda f: HoverController().saturate([math.nan, 0.0, 0.1, 0.0]), NonFiniteError,
                                      "inputs is not finite: u_lat=nan"),
    "initial_state with u = NaN": (lambda f: initial_state({"u": math.nan}), InputError,
                                   "the offset of u must be a finite number, got nan"),
    "initial_state with beta_CR1s = 10 rad": (lambda f: initial_state({"beta_CR1s": 10.0}), InputError,
                                              "the offset of beta_CR1s = 10 rad is outside [-1.5708, 1.5708] rad"),
    "initial_state with phi = 4 rad": (lambda f: initial_state({"phi": 4.0}), InputError, "outside [-3.14159, 3.14159] rad"),
    "initial_state with a 400-digit u": (lambda f: initial_state({"u": int(HUGE)}), InputError,
                                         "the offset of u must be a finite number"),
    "initial_state with a list": (lambda f: initial_state([("u", 1.0)]), InputError, "offsets must be a mapping"),
    "Waypoints 1e308 m away": (lambda f: Waypoints.hold((1e308, 0.0, 0.0)), InputError,
                               "waypoint (1e+308, 0, 0) is 1e+308 m from the origin, beyond the 10000 m of the map"),
    "Waypoints.square of side 1e308": (lambda f: Waypoints.square(1e308, (0.0, 0.0, 0.0)), InputError,
                                       "beyond the 10000 m of the map"),
    "Waypoints.square of side 0": (lambda f: Waypoints.square(0.0, (0.0, 0.0, 0.0)), InputError,
                                   "a square's side must be positive, got 0.0 m"),
    "Waypoints of text": (lambda f: Waypoints("north"), InputError, "waypoints must be finite NED points"),
    "Waypoints at speed 0": (lambda f: Waypoints.hold((0.0, 0.0, 0.0), speed=0.0), InputError,
                             "waypoint speed must be positive, got 0.0"),
    "Wind with shear 1e308": (lambda f: Wind(1.0, 0.0, 0.0, shear_exponent=1e308), InputError,
                              "wind shear_exponent must be at most 1, got 1e+308"),
    "Wind at 1e308 m/s": (lambda f: Wind(1e308, 0.0, 0.0), InputError, "faster than the 60 m/s a flight can meet"),
    "Wind at height 0": (lambda f: Wind(reference_height=0.0), InputError, "wind reference_height must be positive"),
    "Conditions at height 0": (lambda f: Conditions(height=0.0), InputError, "height must be positive, got 0.0"),
    "Conditions at height 1e308": (lambda f: Conditions(height=1e308), InputError, "height must be at most 1000"),
    "turbulence at 400 m": (lambda f: Conditions(turbulence=Turbulence(), height=400.0), InputError,
                            "height = 400 m is above the 304.8 m (1000 ft)"),
}


@pytest.mark.parametrize("name", API)
def test_a_public_function_refuses_a_bad_argument_in_one_line(name, files):
    call, kind, fragment = API[name]
    assert issubclass(kind, MjheliError)
    with pytest.raises(kind) as raised:
        call(files)
    message = str(raised.value)
    assert fragment in message and "\n" not in message, message


def test_a_refused_measurement_leaves_the_controller_as_it_was():
    """`update` with 1e308 refuses before anything moves: the next sample is the one a fresh controller gives."""
    used, fresh = HoverController(), HoverController()
    measurement = initial_state(dict(u=1.0, phi=0.2))[[3, 4, 5, 9, 10, 11, 8]]
    with pytest.raises(InputError):
        used.command([1e308, *measurement[1:]])
    assert not used.started
    np.testing.assert_array_equal(used.command(measurement), fresh.command(measurement))


def test_trims_that_succeeded_still_do():
    """Every failure is a TrimError now; a trim that succeeds is the one it was (the report's 0.1026 rad collective)."""
    result = trim()
    assert abs(result.inputs[2] - 0.1026) < 5e-5 and result.residual < 1e-12


@pytest.fixture
def run(tmp_path, monkeypatch, capsys):
    """`mjheli ARGS` in-process in an empty working directory: (exit status, stdout, stderr lines)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli, "compile_notice", lambda: None)  # a cold kernel cache's first-run line is not the error

    def run(*arguments: str) -> tuple[int, str, list[str]]:
        try:
            code = cli.main(list(arguments))
        except SystemExit as exit_info:
            code = exit_info.code
        captured = capsys.readouterr()
        return code, captured.out, captured.err.splitlines()

    return run


_S = 4.0  # a short duration where one is needed for the check to be the one tested

# (arguments, a fragment of the one line on stderr); files named {name} are those of `files`
CLI = [
    (["fly", "--duration", "1e308"], "argument --duration: '1e308': duration must be at most 3600 s"),
    (["fly", "--duration", "1e9"], "duration must be at most 3600 s"),
    (["fly", "--duration", HUGE], "argument --duration: '10000000000000000000'... (401 characters)"),
    (["fly", "--waypoints", ";"], "argument --waypoints: expected one or more points"),
    (["fly", "--waypoints", ""], "argument --waypoints: expected one or more points"),
    (["fly", "--hold", "--speed", "0"], "argument --speed: must be positive, got '0'"),
    (["fly", "--hold", "--speed", "-1"], "argument --speed: must be positive, got '-1'"),
    (["fly", "--speed", "3"], "argument --speed: the speed along a path needs --hold, --waypoints or --square"),
    (["fly", "--square", "0"], "argument --square: a square's side must be positive, got 0.0 m"),
    (["fly", "--square", "-20"], "argument --square: a square's side must be positive, got -20.0 m"),
    (["fly", "--hold", "1e308,0,0"], "argument --hold: waypoint (1e+308, 0, 0) is 1e+308 m from the origin, beyond the 10000 m"),
    (["fly", "--square", "1e308"], "argument --square: waypoint (1e+308, 1e+308, 0) is 1.41421e+308 m from the origin"),
    (["fly", "--square", "5000"], "the path is 20000 m long: at up to 2 m/s, within the --limit values and with 10 s to settle it takes "
                                  "10018 s, more than the 3600"),
    (["fly", "--square", "20", "--limit", "jerk=1e-300"], "with 10 s to settle it takes inf s, more than the 3600 s"),
    (["fly", "--wind", "5,0,0", "--wind-shear", "1e308"], "wind shear_exponent must be at most 1, got 1e+308"),
    (["fly", "--wind", "5,0,0", "--wind-height", "0"], "argument --wind, --wind-height or --wind-shear: wind reference_height"),
    (["fly", "--height", "0"], "argument --height: height must be positive, got 0.0"),
    (["fly", "--wind", "1e308,0,0"], "faster than the 60 m/s a flight can meet"),
    (["fly", "--turbulence", "light", "--height", "400"], "argument --height: height = 400 m is above the 304.8 m (1000 ft)"),
    (["fly", "--case", HUGE], "argument --case: must be at most 10, got '10000000000000000000'... (401 characters)"),
    (["fly", "--turbulence", "light", "--turbulence-seed", HUGE], "argument --turbulence-seed: must be at most 18446744073709551615"),
    (["fly", "--sensors", "rtk", "--sensor-seed", str(2**64)], "argument --sensor-seed: must be at most 18446744073709551615"),
    (["fly", "--offset", f"u=1{HUGE}"], "argument --offset: cannot read '11000000000000000000'... as a number: it is 402 characters"),
    (["fly", "--offset", "beta_CR1s=10"], "argument --offset: the offset of beta_CR1s = 10 rad is outside [-1.5708, 1.5708] rad"),
    (["fly", "--offset", "w=1e4"], "the offset of w = 10000 m/s is outside [-100, 100] m/s"),
    (["fly", "--params", "{huge}"], "argument --params: {huge}: field 'm' is an integer beyond the range of a float"),
    (["fly", "--sensors", "{huge_sensors}"], "field 'gyro_noise' is an integer beyond the range of a float"),
    (["fly", "--params", "{heavy}"], "argument --params: no hover trim exists for {heavy}: this helicopter cannot hover"),
    (["fly", "--params", "{enormous}"], "argument --params: no hover trim exists for {enormous}: the trim search failed"),
    (["fly", "--params", "{deep}"], "argument --params: {deep}: cannot read parameter file: its arrays or tables are nested"),
    (["fly", "--sensors", "{deep}"], "argument --sensors: {deep}: cannot read sensor file: its arrays or tables are nested"),
    (["fly", "--params", "/dev/zero"], "argument --params: /dev/zero: cannot read parameter file: not a regular file"),
    (["fly", "--params", "{fifo}"], "argument --params: {fifo}: cannot read parameter file: not a regular file"),
    (["fly", "--params", "{large}"], "larger than 1 MiB"),
    (["scenarios", "--cases", "1,1"], "argument --cases: case(s) 1 given more than once in '1,1'"),
    (["scenarios", "--duration", "1e308"], "duration must be at most 3600 s"),
    (["scenarios", "--params", "{enormous}"], "no hover trim exists"),
    (["campaign", "--flights", HUGE], "argument --flights: must be at most"),
    (["campaign", "--envelope", "{deep}", "--flights", "2"], "cannot read the envelope file: its arrays or tables are nested"),
    (["campaign", "--params", "{heavy}", "--flights", "2"], "no hover trim exists"),
]


@pytest.mark.parametrize("arguments, fragment", CLI, ids=[" ".join(a)[:60] for a, _ in CLI])
def test_the_command_refuses_a_bad_argument_in_one_line(arguments, fragment, files, run, tmp_path):
    arguments = [argument.format(**files) for argument in arguments]
    code, out, err = run(*arguments)
    assert code == 2 and out == ""
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith(f"mjheli {arguments[0]}: error: ") and err[0].endswith(f"(see mjheli {arguments[0]} --help)")
    assert fragment.format(**files) in err[0], err[0]
    assert list(tmp_path.iterdir()) == []  # nothing flown or written (the default recording would be mjheli-fly.rrd)


@pytest.mark.parametrize("command, flown", [("fly", "fly"), ("scenarios", "run_scenarios")])
def test_ctrl_c_ends_in_one_line_and_status_130(command, flown, run, monkeypatch, tmp_path):
    """Ctrl-C while `mjheli fly` or `scenarios` flies: "interrupted", exit 130, no traceback, nothing written."""

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, flown, interrupted)
    code, out, err = run(command, "--duration", "1")
    assert code == 130 and out == ""
    assert err == [f"mjheli {command}: interrupted"]
    assert list(tmp_path.iterdir()) == []


def test_fly_help_names_the_defaults_and_the_bounds(run):
    code, out, _ = run("fly", "--help")
    text = " ".join(out.split())
    assert code == 0
    assert "controller design (default derived)" in text
    assert ("seconds to fly, at most 3600 (default 20; with --square or --waypoints the time the path's reference takes, "
            "stopping at each corner, plus 10 s") in text
    assert "at most 10000 m for x/y/z, 100 m/s for u/v/w, 3.14159 rad for phi/theta/psi" in text
    assert "within 10000 m of the start" in text and "0 to 1 (default 0: uniform" in text
