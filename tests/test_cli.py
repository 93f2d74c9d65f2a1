"""The `mjheli` command: `fly` end to end (summary and the .rrd it writes), its argument checks,
`scenarios` (JSON and table) and the installed console script."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from mjheli import cli
from mjheli.control.controller import HoverController
from mjheli.flights import flight
from mjheli.flights.flight import SCENARIOS, fly, initial_state, make_plant, replay
from mjheli.physics.frames import flip_yz
from mjheli.physics.state import INPUT_NAMES, POSITION, VELOCITY, U
from mjheli.recording import viewer

from rrd import read_columns, series

REPO = Path(__file__).resolve().parents[1]
FLY_SECONDS = 1.0
SUMMARY_LINES = ("time to hover:", "largest mujoco/reference difference in body velocity:", "samples saturated:")


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """`mjheli fly --duration 1 --save f.rrd`: (exit code, stdout, the .rrd path)."""
    path = tmp_path_factory.mktemp("fly") / "f.rrd"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli.main(["fly", "--duration", str(FLY_SECONDS), "--save", str(path)])
    return code, out.getvalue(), path


@pytest.fixture(scope="module")
def same_flight():
    """The CLI's default flight flown here: (MuJoCo trajectory, reference states)."""
    start = initial_state(SCENARIOS[cli.DEFAULT_CASE].offsets)
    trajectory = fly(make_plant("mujoco"), HoverController("derived"), start, duration=FLY_SECONDS)
    return trajectory, replay(make_plant("reference"), trajectory)


def test_fly_prints_the_summary_and_the_recording_path(flown):
    """`mjheli fly` returns 0 and prints time to hover, model difference, saturation and the path."""
    code, out, path = flown
    assert code == 0
    assert out.startswith(f"mjheli fly: case {cli.DEFAULT_CASE}: phi = theta = psi = pi/4, derived design, 1 s")
    for line in SUMMARY_LINES:
        assert line in out, line
    assert "(report: 14 s)" in out  # case 8 of Table 11.5
    assert re.search(r"samples saturated: u_lat \d+\.\d%, u_long \d+\.\d%, u_col 0%, u_ped \d+\.\d%", out), out
    resolved = path.resolve()
    assert f"recording: {resolved}  (open with: {shlex.join([str(viewer.find_executable()), str(resolved)])})" in out
    assert path.stat().st_size > 10_000


def test_fly_recording_holds_the_flight_exactly(flown, same_flight):
    """The .rrd holds both models' velocity and the applied inputs bit for bit, the pose to float32."""
    _, _, path = flown
    trajectory, reference_states = same_flight
    columns = read_columns(path)
    entities = {entity for entity, _ in columns}
    for entity in ("world/mujoco", "world/reference", "signals/velocity/mujoco", "signals/velocity/reference",
                   "signals/inputs/u_lat/applied", "description"):
        assert f"/{entity}" in entities, entity
    nanoseconds = np.round(trajectory.time * 1e9).astype(np.int64)
    assert len(nanoseconds) == 51 and nanoseconds[-1] == 1_000_000_000
    for entity, expected in [
        ("signals/velocity/mujoco", trajectory.state[:, VELOCITY]),
        ("signals/velocity/reference", reference_states[:, VELOCITY]),
        *((f"signals/inputs/{name}/applied", trajectory.applied[:, [i]]) for i, name in enumerate(INPUT_NAMES)),
    ]:
        times, values = series(columns, entity)
        np.testing.assert_array_equal(times, nanoseconds, err_msg=entity)
        np.testing.assert_array_equal(values, expected, err_msg=entity)  # float64 scalars: exact
    times, translation = columns["/world/mujoco", "Transform3D:translation"]
    np.testing.assert_array_equal(times, nanoseconds)
    expected = np.array([flip_yz(*row) for row in trajectory.state[:, POSITION]])
    np.testing.assert_allclose(np.array(translation)[:, 0], expected, rtol=1e-6, atol=1e-6)  # float32
    assert np.ptp(expected, axis=0).max() > 0.1  # the helicopter moved: the comparison means something
    _, text = columns["/description", "TextDocument:text"]
    assert all(line in text[-1][0] for line in SUMMARY_LINES)


def test_fly_headless_prints_the_summary_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """`mjheli fly --headless` prints the summary without a recording line and leaves no file."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["fly", "--headless", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert all(line in out for line in SUMMARY_LINES) and "recording:" not in out
    assert list(tmp_path.iterdir()) == []


def test_fly_headless_with_save_is_refused(tmp_path, monkeypatch, capsys):
    """`--headless --save x` exits 2, says why in one line on stderr that points at the help, and flies nothing."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["fly", "--headless", "--save", "x.rrd", "--duration", "0.2"])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.err == ("mjheli fly: error: --headless records nothing; it cannot be combined with --save, --spawn or "
                            "--connect (see mjheli fly --help)\n")
    assert captured.out == ""
    assert list(tmp_path.iterdir()) == []


def test_fly_custom_offsets(capsys):
    """`--offset phi=pi/4 --offset u=3` flies from that start and names it in the summary."""
    assert cli.main(["fly", "--headless", "--offset", "phi=pi/4", "--offset", "u=3", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"mjheli fly: phi = {math.pi / 4:g}, u = 3, derived design")
    assert "(report:" not in out  # no Table 11.5 case to compare with


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--offset", "bogus=1"], "expected NAME=VALUE with NAME one of"),
        (["--offset", "phi=abc"], "cannot read 'abc' as a number"),
        (["--offset", "phi"], "expected NAME=VALUE"),
        (["--duration", "-1"], "'-1': duration must be a whole number of 0.02 s controller samples (at least one)"),
        (["--duration", "0.03"], "'0.03': duration must be a whole number of 0.02 s controller samples"),
        (["--duration", "nan"], "'nan': duration [s] must be a finite number, got nan"),
        (["--duration", "0.01"], "controller samples (at least one), got 0.01 s"),
        (["--offset", "phi=1", "--offset", "phi=2"], "phi is given more than once"),
        (["--case", "11"], "must be at most 10, got '11'"),
        (["--case", "8", "--offset", "u=1"], "not allowed with argument"),
        (["--params", "/nonexistent/heli.toml"], "/nonexistent/heli.toml: cannot read parameter file"),
    ],
)
def test_fly_rejects_bad_arguments(arguments, message, capsys):
    """A bad value ends in argparse's error (exit 2) naming the argument and the problem."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["fly", *arguments])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and f"argument {arguments[0]}" in err, err


@pytest.fixture
def heavier(tmp_path):
    """A copy of the report's file with the mass raised from 44.4 to 50 kg."""
    text = (REPO / "models" / "r50.toml").read_text()
    path = tmp_path / "heavier.toml"
    path.write_text(re.sub(r"^m = \[[0-9.]+,", "m = [50.0,", text, count=1, flags=re.MULTILINE))
    assert path.read_text() != text
    return path


def test_fly_flies_and_names_the_helicopter_of_params(heavier, tmp_path, capsys):
    """`--params FILE`: the summary and the recording name the file, and the flight is that helicopter's."""
    recording = tmp_path / "heavier.rrd"
    assert cli.main(["fly", "--params", str(heavier), "--duration", "1", "--save", str(recording)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[1] == f"  helicopter: {heavier}"
    (text,) = read_columns(recording)[("/description", "TextDocument:text")][1]
    assert f"- helicopter: {heavier}" in text[0]
    assert cli.main(["fly", "--headless", "--duration", "1"]) == 0
    default = capsys.readouterr().out
    assert "helicopter: " in default and str(heavier) not in default
    assert default.splitlines()[2:] != out.splitlines()[2:5]  # another aircraft, another flight


def test_fly_flies_the_flight_validated_model_and_the_recording_says_so(tmp_path, capsys):
    """models/r50-flight.toml through the command: its options, its pedal in rad, its name."""
    flight_file = REPO / "models" / "r50-flight.toml"
    recording = tmp_path / "flight.rrd"
    assert cli.main(["fly", "--params", str(flight_file), "--duration", "10", "--save", str(recording)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[1] == f"  helicopter: {flight_file}"
    assert re.search(r"time to hover: [0-9.]+ s", out), out
    (text,) = read_columns(recording)[("/description", "TextDocument:text")][1]
    assert f"- helicopter: {flight_file}" in text[0]


def test_scenarios_fly_the_helicopter_of_params(heavier, capsys):
    arguments = ["scenarios", "--cases", "10", "--duration", "1", "--plant", "reference", "--json"]
    assert cli.main([*arguments, "--params", str(heavier)]) == 0
    heavy = json.loads(capsys.readouterr().out)
    assert cli.main(arguments) == 0
    assert heavy[0]["peak_saturation"] != json.loads(capsys.readouterr().out)[0]["peak_saturation"]


def test_scenarios_json_has_one_object_per_case_and_plant(capsys):
    """`mjheli scenarios --cases 10 --duration 2 --json` lists case 10 on both plants."""
    assert cli.main(["scenarios", "--cases", "10", "--duration", "2", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert isinstance(records, list) and [r["plant"] for r in records] == ["mujoco", "reference"]
    for record in records:
        assert record["case"] == 10 and record["design"] == "derived" and record["report_time_s"] == 10.0
        assert record["time_to_hover_s"] is None or 0.0 <= record["time_to_hover_s"] <= 2.0
        assert record["error"] is None
        assert set(record["peak_saturation"]) == {"u_lat", "u_long", "u_col", "u_ped"}
        assert 0.0 <= record["max_velocity_difference_m_s"] < 1e-6  # same rotor models, two integrators


def test_scenarios_table_reports_the_euler_singularity(capsys):
    """The reference model cannot start at theta = pi/2 (case 5): the table says so instead of failing."""
    assert cli.main(["scenarios", "--cases", "5", "--plant", "reference", "--duration", "0.1"]) == 0
    out = capsys.readouterr().out
    header, rule, row, *notes = out.splitlines()
    assert header.startswith("case") and set(rule) <= {"-", " "} and row.split()[0] == "5"
    assert len(notes) == 1 and notes[0].startswith("case 5 reference derived: reference model cannot fly from theta = pi/2")
    assert "Euler singularity" in notes[0]


def _console_script() -> str:
    """The installed `mjheli` entry point: beside this interpreter, else on PATH."""
    beside = Path(sys.executable).with_name("mjheli")
    found = str(beside) if beside.exists() else shutil.which("mjheli")
    assert found, "the mjheli console script is not installed (pip install -e .)"
    return found


@pytest.mark.slow
def test_the_installed_console_script_runs(tmp_path):
    """`mjheli --help` and `mjheli fly --headless --duration 0.5` run as a separate process (with this
    checkout's mjheli first on the path, wherever the installed script's package points)."""
    script, environment = _console_script(), {**os.environ, "PYTHONPATH": str(REPO)}
    helped = subprocess.run([script, "--help"], capture_output=True, text=True, timeout=60, cwd=tmp_path, env=environment)
    assert helped.returncode == 0 and "fly" in helped.stdout and "scenarios" in helped.stdout
    flew = subprocess.run([script, "fly", "--headless", "--duration", "0.5"], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path, env=environment)
    assert flew.returncode == 0, flew.stderr
    assert all(line in flew.stdout for line in SUMMARY_LINES)
    assert list(tmp_path.iterdir()) == []


def test_fly_reports_a_failed_flight_instead_of_a_traceback(capsys):
    """A flight that fails (it sinks at 10 m/s onto the ground 1 m below) ends in a one-line message and exit status 1."""
    assert cli.main(["fly", "--headless", "--hold", "--height", "1", "--offset", "w=10", "--duration", "1"]) == 1
    error = capsys.readouterr().err
    assert error.startswith("mjheli fly: the mujoco flight failed:") and "reached the ground" in error
    assert len(error.splitlines()) == 1


@pytest.mark.parametrize(
    "share, text",
    [(0.0, "0%"), (1 / 1001, "0.1%"), (1 / 15001, "<0.1%"), (0.0629, "6.3%"), (1 - 1 / 15001, ">99.9%"), (1.0, "100%")],
)
def test_saturation_shares_show_early_clipping(share, text):
    """One decimal, so one clipped sample in 1001 shows as 0.1%; below that "<0.1%", never a bare 0%."""
    assert cli.format_share(share) == text


def test_a_replay_that_drifts_is_kept_up_to_where_it_stopped(tmp_path, monkeypatch, capsys):
    """A replay that stops following the flight (here: the flight's u nudged by 2 m/s from 0.5 s,
    beyond replay's 1 m/s) is recorded up to there, marked in `events`, and the summary says where."""

    def nudged_replay(plant, trajectory):
        state = trajectory.state.copy()
        state[25:, U] += 2.0
        return replay(plant, dataclasses.replace(trajectory, state=state))

    monkeypatch.setattr(flight, "replay", nudged_replay)
    path = tmp_path / "f.rrd"
    assert cli.main(["fly", "--duration", str(FLY_SECONDS), "--save", str(path)]) == 0
    out = capsys.readouterr().out
    assert ("  reference model recorded up to t = 0.48 s only: replay on the reference plant diverged at t = 0.50 s: "
            "u differs by 2 (limit 1.0)") in out
    assert "largest mujoco/reference difference in body velocity:" in out
    columns = read_columns(path)
    times, _ = series(columns, "signals/velocity/reference")
    assert len(times) == 25 and times[-1] == 480_000_000
    times, text = columns[("/events", "TextLog:text")]
    assert list(times) == [500_000_000] and "the reference replay stopped following the flight at t = 0.5 s" in text[0][0]


@pytest.mark.slow  # a separate process
@pytest.mark.parametrize("reader", ["head -1", "gone before the first line"])
def test_fly_into_a_pipe_whose_reader_left_ends_quietly(reader, tmp_path):
    """`mjheli fly | head -1`, and a reader that left before anything was printed: no BrokenPipeError
    traceback, exit status 0, and the recording is still written."""
    command = [sys.executable, "-m", "mjheli.cli", "fly", "--duration", "0.2"]
    environment = {**os.environ, "PYTHONPATH": str(REPO)}  # this checkout's mjheli
    with tempfile.TemporaryFile() as errors:
        if reader == "head -1":
            flying = subprocess.Popen(command, cwd=tmp_path, env=environment, stdin=subprocess.DEVNULL,
                                      stdout=subprocess.PIPE, stderr=errors)
            head = subprocess.Popen(["head", "-1"], stdin=flying.stdout, stdout=subprocess.PIPE)
            flying.stdout.close()  # head alone reads it now
            first, _ = head.communicate(timeout=120)
            assert first.decode().startswith("mjheli fly: case 8")
        else:
            read_end, write_end = os.pipe()
            os.close(read_end)
            flying = subprocess.Popen(command, cwd=tmp_path, env=environment, stdin=subprocess.DEVNULL,
                                      stdout=write_end, stderr=errors)
            os.close(write_end)
        try:
            code = flying.wait(timeout=120)
        finally:
            if flying.poll() is None:
                flying.kill()
                flying.wait(timeout=30)
        errors.seek(0)
        stderr = errors.read().decode()
    assert code == 0 and "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr
    assert (tmp_path / cli.DEFAULT_RECORDING).stat().st_size > 10_000


def test_scenarios_help_describes_the_command_and_its_options(capsys):
    """`mjheli scenarios --help`: a description, help for --plant and --design, and what --json prints."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["scenarios", "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps to the terminal's width
    assert "Fly the cases of Table 11.5 on the chosen plants with the chosen controller designs" in text
    for option, words in [("--plant", "plant to fly on"), ("--design", "controller design:"),
                          ("--json", "print one JSON array of objects instead of the table, one object per case, plant and design")]:
        assert words in text.split(f"{option} ", 1)[1], option


def test_fly_in_real_conditions_prints_them_and_the_hold_error(tmp_path, capsys):
    """`mjheli fly` with wind, turbulence, sensors, servos and a hold: the summary says what it
    met and how close it held; the recording carries the wind and the sensors."""
    recording = tmp_path / "gusty.rrd"
    arguments = ["fly", "--wind", "5,0,0", "--turbulence", "moderate", "--sensors", "rtk", "--servos", "--hold",
                 "--duration", "4", "--save", str(recording)]
    assert cli.main(arguments) == 0
    out = capsys.readouterr().out
    assert "hover start" in out.splitlines()[0]
    assert "  conditions: wind (5, 0, 0) m/s at 6.096 m, moderate turbulence (seed 0), sensors " in out
    assert re.search(r"hold error: 95th percentile [0-9.]+ m, largest [0-9.]+ m", out), out
    columns = read_columns(recording)
    assert any(path == "/signals/conditions/wind" for path, _ in columns)
    assert any(path == "/signals/sensors/gps_position/measured" for path, _ in columns)


@pytest.mark.parametrize("arguments, message", [
    (["--wind", "5,0"], "expected three numbers N,E,D"),
    (["--sensors", "nosuch"], "nosuch"),
    (["--servos", "0.04"], "expected TAU,TRAVEL"),
    (["--turbulence", "hurricane"], "invalid choice"),
    (["--hold", "--square", "20"], "not allowed with argument"),
])
def test_fly_refuses_bad_conditions_before_flying(arguments, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["fly", "--headless", *arguments])
    assert exit_info.value.code == 2
    assert re.search(message, capsys.readouterr().err)


@pytest.mark.parametrize("arguments, seconds, completed", [
    # four 2 m legs at 2 m/s, each from rest to rest at 2 m/s^2 and 2 m/s^3 (guidance.rest_to_rest): 3.17 s each; 10 s to settle
    (["--square", "2"], 23, "path completed: 100% of 8 m at up to 2 m/s"),
    (["--waypoints", "3,4,0;3,4,-2", "--speed", "1"], 20, "path completed: 100% of 2 m at up to 1 m/s"),  # 5 m there, 2 m on
])
def test_a_path_is_flown_for_its_reference_time_and_summarised_by_it(arguments, seconds, completed, capsys):
    """--square and --waypoints without --duration fly the time the path's reference takes plus 10 s to settle,
    and the summary tells how much of the path was flown and how close, instead of a time to hover."""
    assert cli.main(["fly", "--headless", *arguments]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"mjheli fly: hover start, derived design, {seconds} s on the MuJoCo plant")
    assert f"\n  {completed}\n" in out and "time to hover" not in out
    assert re.search(r"\n  cross-track error: 95th percentile [0-9.]+ m, largest [0-9.]+ m", out), out


def test_a_path_cut_short_by_duration_says_how_much_of_it_was_flown(capsys):
    assert cli.main(["fly", "--headless", "--square", "20", "--duration", "2"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"\n  path completed: [1-9]\.\d% of 80 m at up to 2 m/s\n", out), out


def test_a_replay_that_never_flew_is_not_compared(capsys):
    """Case 5 starts at theta = pi/2, the reference model's singularity: its replay holds the start only,
    so there is no difference to print (it was "0 m/s")."""
    assert cli.main(["fly", "--headless", "--case", "5", "--duration", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "\n  largest mujoco/reference difference in body velocity: not comparable (the reference replay did not fly)\n" in out
    assert "reference model recorded up to t = 0 s only" in out
