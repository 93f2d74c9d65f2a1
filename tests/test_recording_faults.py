"""Recording and viewer faults: paths that cannot be written are refused before the flight, a full
disk, a failed verification or a kill never leave a broken file under the target's name nor harm
the previous one, and a viewer that is not there, does not answer or has no display to open on
costs a message and a bounded wait, never the flight.

Whatever may block runs in a child process under a timeout; only 127.0.0.1 is contacted.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from mjheli import cli
from mjheli.control.controller import HoverController
from mjheli.errors import RecordingError, ViewerError
from mjheli.flights.flight import SCENARIOS, fly, initial_state, make_plant
from mjheli.recording import flight_recording as recording
from mjheli.recording import viewer
from mjheli.recording.flight_recording import save_recording

REPO = Path(__file__).resolve().parents[1]
CHILD_ENV = {**os.environ, "PYTHONPATH": str(REPO)}  # children import this checkout's mjheli
PREVIOUS = b"the previous recording, which must survive"
FLY = ["fly", "--duration", "0.2"]
SUMMARY_START = "mjheli fly: case 8"


@pytest.fixture(scope="module")
def flight():
    """A 0.2 s flight of the CLI's default case (no replay: the recording does not need one here)."""
    start = initial_state(SCENARIOS[cli.DEFAULT_CASE].offsets)
    return fly(make_plant("mujoco"), HoverController("derived"), start, duration=0.2)


@pytest.fixture(scope="module")
def saved(flight, tmp_path_factory) -> Path:
    return save_recording(flight, None, tmp_path_factory.mktemp("saved") / "flight.rrd")


def _chunks(path: Path) -> int:
    return sum(1 for _ in RrdReader(path).store().stream())


def _mjheli(arguments: list[str], cwd: Path, timeout: float = 120, **environment) -> tuple[int, str, float]:
    """`python -m mjheli.cli ARGUMENTS` in a child: (exit status, stdout and stderr interleaved, seconds)."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "mjheli.cli", *arguments], cwd=cwd, stdin=subprocess.DEVNULL,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout,
                          env={**CHILD_ENV, **environment})
    return done.returncode, done.stdout, time.monotonic() - start


@contextlib.contextmanager
def mute_listener():
    """A port on 127.0.0.1 that accepts TCP connections (the kernel does) and never answers."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(16)
        yield f"rerun+http://127.0.0.1:{server.getsockname()[1]}/proxy"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


# --- --save targets that cannot be written: refused before the flight ---------------------------


@pytest.mark.parametrize(
    "target, reason",
    [
        ("missing/x.rrd", "does not exist"),
        ("somefile/x.rrd", "is not a directory"),
        (".", "it is a directory"),
        ("", "the path is empty"),
        ("/dev/full", "not a regular file"),
        ("/proc/x.rrd", "cannot create a file in /proc"),
    ],
)
def test_unwritable_save_paths_are_refused_before_the_flight(target, reason, tmp_path, monkeypatch, capsys):
    """One line on stderr naming the path and why, exit status 2, nothing flown or written."""
    if target.startswith("/") and not Path(target).parent.is_dir():
        pytest.skip(f"{Path(target).parent} does not exist here")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "somefile").write_bytes(b"")
    monkeypatch.setattr(cli, "fly", lambda *a, **k: pytest.fail("flew although the recording cannot be written"))
    assert cli.main([*FLY, "--save", target]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.splitlines()) == 1, captured.err
    assert f"cannot write the recording to {target!r}" in captured.err and reason in captured.err, captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["somefile"]


def test_a_read_only_directory_is_refused(tmp_path, monkeypatch, capsys):
    """Root may write anywhere, so read-only is os.access saying no: refused the same way."""
    monkeypatch.setattr(os, "access", lambda path, mode, **k: Path(path) != tmp_path)
    monkeypatch.setattr(cli, "fly", lambda *a, **k: pytest.fail("flew although the recording cannot be written"))
    assert cli.main([*FLY, "--save", str(tmp_path / "x.rrd")]) == 2
    assert f"directory {tmp_path} is not writable" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# --- writes that fail: the target keeps what it held ---------------------------------------------


def test_a_disk_filling_during_the_write_leaves_the_previous_file(tmp_path, monkeypatch, capsys):
    """ENOSPC after 1000 bytes: the summary is out, the error names the path and the reason, the
    older file is bit-identical and no partial file is left beside it."""
    target = tmp_path / "f.rrd"
    target.write_bytes(PREVIOUS)
    write = os.write
    written = [0]

    def full_disk(fd, data):
        if fd <= 2:  # the terminal
            return write(fd, data)
        if written[0] >= 1000:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        count = write(fd, bytes(data[: 1000 - written[0]]))
        written[0] += count
        return count

    monkeypatch.setattr(os, "write", full_disk)
    assert cli.main([*FLY, "--save", str(target)]) == 1
    captured = capsys.readouterr()
    assert captured.out.startswith(SUMMARY_START) and "recording:" not in captured.out
    assert f"cannot write the recording {target}: No space left on device" in captured.err
    assert f"no recording was written; the older {target} was left untouched" in captured.err
    assert target.read_bytes() == PREVIOUS
    assert [p.name for p in tmp_path.iterdir()] == ["f.rrd"]


def test_a_recording_that_does_not_read_back_is_not_renamed_into_place(flight, tmp_path, monkeypatch):
    """The temporary file is checked (footer, every chunk) before the rename: a failed check
    raises RecordingError, keeps the old file and removes the temporary one."""
    target = tmp_path / "f.rrd"
    target.write_bytes(PREVIOUS)
    monkeypatch.setattr(recording.rerun_bindings, "check_for_rrd_footer", lambda path: False)
    with pytest.raises(RecordingError, match="has no footer"):
        save_recording(flight, None, target)
    assert target.read_bytes() == PREVIOUS
    assert [p.name for p in tmp_path.iterdir()] == ["f.rrd"]


def test_a_recording_is_complete_and_keeps_the_old_files_permissions(flight, tmp_path):
    """Written whole (footer, every chunk decodes), and replacing a file keeps its mode."""
    target = tmp_path / "f.rrd"
    target.write_bytes(PREVIOUS)
    target.chmod(0o640)
    assert save_recording(flight, None, target) == target
    assert recording.rerun_bindings.check_for_rrd_footer(str(target)) and _chunks(target) > 10
    assert target.stat().st_mode & 0o777 == 0o640
    assert [p.name for p in tmp_path.iterdir()] == ["f.rrd"]


KILLED_WRITER = """
import os, sys, time
import rerun as rr
from mjheli.cli import DEFAULT_CASE
from mjheli.control.controller import HoverController
from mjheli.flights.flight import SCENARIOS, fly, initial_state, make_plant
from mjheli.recording.flight_recording import save_recording

def stop_here():
    print("ready", flush=True)
    time.sleep(120)

if sys.argv[2] == "logging":
    rr.send_columns = lambda *args, **kwargs: stop_here()
else:  # half the file written, then the kill
    write = os.write
    os.write = lambda fd, data: (write(fd, bytes(data[: len(data) // 2])), stop_here())
start = initial_state(SCENARIOS[DEFAULT_CASE].offsets)
save_recording(fly(make_plant("mujoco"), HoverController("derived"), start, 0.2), None, sys.argv[1])
"""


@pytest.mark.slow  # a separate process
@pytest.mark.parametrize("killed_while", ["logging", "writing"])
def test_a_killed_write_leaves_the_previous_file_intact(killed_while, tmp_path):
    """SIGKILL while the recording is logged, and half-way through writing the file: the target
    is still the previous file, bit for bit; at most a hidden temporary file is left."""
    target = tmp_path / "f.rrd"
    target.write_bytes(PREVIOUS)
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(target), killed_while], cwd=tmp_path,
                             stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=CHILD_ENV)
    try:
        ready, _, _ = select.select([child.stdout], [], [], 120)
        reached = ready and child.stdout.readline() == b"ready\n"
        child.send_signal(signal.SIGKILL)
        _, errors = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate(timeout=30)
    assert reached, f"the writer never got to where it is killed: {errors.decode()[-2000:]}"
    assert child.returncode == -signal.SIGKILL
    assert target.read_bytes() == PREVIOUS
    left = sorted(p.name for p in tmp_path.iterdir() if p != target)
    assert all(name.startswith(".f.rrd.") and name.endswith(".part") for name in left), left
    assert len(left) == (killed_while == "writing")


def test_a_failed_flight_says_no_recording_was_written(tmp_path, monkeypatch, capsys):
    """`fly --hold --height 1 --offset w=10 --save F` sinks onto the ground: it says so, says no recording
    was written and that the older F was left untouched (bit-identical); without an older file, none appears."""
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "f.rrd"
    target.write_bytes(PREVIOUS)
    failing = ["fly", "--hold", "--height", "1", "--offset", "w=10", "--duration", "1"]
    assert cli.main([*failing, "--save", str(target)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("mjheli fly: the mujoco flight failed:") and "reached the ground" in err
    assert err.rstrip().endswith(f"mjheli fly: no recording was written; the older {target} was left untouched")
    assert target.read_bytes() == PREVIOUS
    target.unlink()
    assert cli.main(failing) == 1
    assert capsys.readouterr().err.rstrip().endswith("mjheli fly: no recording was written")
    assert list(tmp_path.iterdir()) == []


# --- viewers: not there, mute, without a display --------------------------------------------------


@pytest.mark.slow  # a separate process
@pytest.mark.parametrize("url", [None, "rerun+http://127.0.0.1:1/proxy"])
def test_connect_without_a_viewer_returns_at_once_and_keeps_the_flight(url, tmp_path):
    """`fly --connect [URL]` with nothing listening: exit 0 in seconds, the summary first, then one
    message naming the URL and the saved file, which is complete."""
    if url is None and viewer.listening(viewer.DEFAULT_URL):
        pytest.skip("a rerun viewer is running at the default address")
    code, output, seconds = _mjheli([*FLY, "--connect", *([url] if url else [])], tmp_path, timeout=60)
    saved = tmp_path / cli.DEFAULT_RECORDING
    assert code == 0, output
    message = f"no rerun viewer at {url or viewer.DEFAULT_URL}"
    assert output.startswith(SUMMARY_START) and output.index("recording:") < output.index(message), output
    assert f"the flight is saved in {saved}" in output
    assert _chunks(saved) > 10
    assert seconds < 30


def test_a_viewer_that_never_answers_is_given_up_after_the_timeout(saved):
    """Something listens but never speaks gRPC: send gives up after its timeout with a clear error
    (the stream runs in a child that is killed, so nothing is left waiting in this process)."""
    with mute_listener() as url:
        start = time.monotonic()
        with pytest.raises(ViewerError, match=r"took the recording within 1 s .*does not answer"):
            viewer.send(saved, url, timeout=1.0)
    assert time.monotonic() - start < 5


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # what a rerun server saves as it streams
def test_a_running_viewer_gets_the_saved_recording(saved, tmp_path):
    """A display-less rerun server on 127.0.0.1 receives the file's own recording from `send`, and
    `open_recording` hands the file to it instead of opening a window."""
    port, received = _free_port(), tmp_path / "received.rrd"
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    server = subprocess.Popen([str(viewer.find_executable()), "--bind", "127.0.0.1", "--port", str(port), "--save",
                               str(received)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while not viewer.listening(url, 0.2):
            assert time.monotonic() < deadline and server.poll() is None, "the rerun server did not start"
            time.sleep(0.05)
        viewer.send(saved, url)
        assert viewer.open_recording(saved, port=port) == f"sent to the rerun viewer already running on port {port}"
        time.sleep(0.5)  # let it write what it got
    finally:
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(timeout=10)
    sent = RrdReader(saved).recordings()[0].recording_id
    assert [r.recording_id for r in RrdReader(received).recordings()] == [sent]
    assert sum(1 for _ in RrdReader(received).stream()) >= 2 * _chunks(saved)  # sent twice


@pytest.mark.slow  # a separate process
def test_spawn_without_a_display_or_activated_venv_keeps_the_flight(tmp_path):
    """`fly --spawn` as the README runs it (PATH without the venv's bin) on a machine without a
    display: exit 0, a message saying there is no display, the flight saved, and an 'open with'
    line naming a viewer that exists."""
    if viewer.listening(viewer.DEFAULT_URL):
        pytest.skip("a rerun viewer is running at the default address")
    environment = {k: v for k, v in CHILD_ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "RERUN_CLI_PATH")}
    done = subprocess.run([sys.executable, "-m", "mjheli.cli", *FLY, "--spawn"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60, env={**environment, "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    assert "no display (DISPLAY and WAYLAND_DISPLAY are unset)" in done.stderr
    assert f"the flight is saved in {tmp_path / cli.DEFAULT_RECORDING}" in done.stderr
    command = shlex.split(done.stdout.split("(open with: ", 1)[1].split(")", 1)[0])
    assert Path(command[0]).is_file() and os.access(command[0], os.X_OK)
    assert command[1:] == [str(tmp_path / cli.DEFAULT_RECORDING)]


def test_the_viewer_is_found_without_the_venv_on_path(monkeypatch, tmp_path):
    """With PATH=/usr/bin:/bin the viewer that rerun-sdk ships is still found, and the 'open with'
    command runs as printed."""
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    monkeypatch.delenv("RERUN_CLI_PATH", raising=False)
    hint = viewer.how_to_open(tmp_path / "f.rrd")
    assert hint.startswith("open with: ")
    executable, file = shlex.split(hint.removeprefix("open with: "))
    assert Path(executable) == viewer.find_executable() and file == str(tmp_path / "f.rrd")
    version = subprocess.run([executable, "--version"], capture_output=True, text=True, timeout=60)
    assert version.returncode == 0 and version.stdout.startswith("rerun-cli")


def test_bad_viewer_urls_are_refused_before_the_flight(capsys):
    """`--connect` takes rerun's URL form only; anything else is argparse's error, exit 2."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main([*FLY, "--connect", "http://127.0.0.1:9876/proxy"])
    assert exit_info.value.code == 2
    assert "not a rerun viewer URL: 'http://127.0.0.1:9876/proxy'" in capsys.readouterr().err
