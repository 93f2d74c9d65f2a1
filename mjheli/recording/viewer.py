"""The rerun viewer: finding the one the installed rerun-sdk ships, telling whether one listens at a
URL, streaming a saved recording to it within a deadline, and opening one in a new viewer.

rerun-sdk 0.41 can wait forever on a viewer that is not there or does not answer (a flush with many
chunks queued, a disconnect from a mute listener, its own shutdown at exit), so every wait here has
a timeout: nothing listening is found out by a TCP check, and the stream itself runs in a child
process that is killed at its deadline. All of it works on the file already written
(`mjheli.recording.flight_recording.save_recording`): a viewer can fail, the flight stays.
"""

from __future__ import annotations

import importlib.util
import os
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import urllib.parse
from importlib.metadata import version
from pathlib import Path

from mjheli.errors import InputError, ViewerError

DEFAULT_PORT = 9876  # rerun's: the SDK's default URL and a spawned viewer's port
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
CONNECT_TIMEOUT = 1.0  # s for the TCP check: a local viewer answers in well under a millisecond
SEND_TIMEOUT = 10.0  # s for the whole stream; a 20 s flight takes 0.6 s to a local viewer, mostly the child starting
SPAWN_WAIT = 1.5  # s: a viewer that cannot start (no display, bad file) exits within this
_SCHEMES = ("rerun", "rerun+http", "rerun+https")
_EXECUTABLE = "rerun.exe" if os.name == "nt" else "rerun"


def address(url: str) -> tuple[str, int]:
    """(host, port) of a rerun viewer URL; InputError (a ValueError) for one rerun's gRPC sink would reject."""
    if not isinstance(url, str):
        raise InputError(f"a rerun viewer URL is text such as {DEFAULT_URL!r}, got {url!r}")
    try:
        parts = urllib.parse.urlsplit(url)
        port = parts.port or DEFAULT_PORT
    except ValueError:  # a malformed address such as "http://[::1", a port that is not a number or out of range
        parts, port = None, None
    if parts is None or parts.scheme not in _SCHEMES or parts.path != "/proxy" or not parts.hostname or port is None:
        raise InputError(f"not a rerun viewer URL: {url!r} (expected e.g. {DEFAULT_URL})")
    return parts.hostname, port


def listening(url: str, timeout: float = CONNECT_TIMEOUT) -> bool:
    """Whether something accepts TCP connections at the URL's host and port. It need not be a
    viewer, so what follows must still be bounded; but nothing there fails here, at once."""
    try:
        with socket.create_connection(address(url), timeout=timeout):
            return True
    except OSError:  # refused, timed out, unresolvable, unreachable
        return False


def find_executable() -> Path | None:
    """The viewer binary of this interpreter's rerun-sdk, found without an activated venv: the
    RERUN_CLI_PATH override, the binary the `rerun_cli` package ships, the scripts beside this
    interpreter, then PATH."""
    candidates = [Path(os.environ["RERUN_CLI_PATH"])] if os.environ.get("RERUN_CLI_PATH") else []
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin:
        package = Path(spec.origin).parent
        if sys.platform == "darwin":
            candidates.append(package / "Rerun.app" / "Contents" / "MacOS" / "Rerun")
        candidates.append(package / _EXECUTABLE)
    candidates.append(Path(sys.executable).parent / _EXECUTABLE)
    if on_path := shutil.which(_EXECUTABLE):
        candidates.append(Path(on_path))
    return next((c for c in candidates if c.is_file() and os.access(c, os.X_OK)), None)


def _not_found() -> str:
    return (f"no rerun viewer found: reinstall rerun-sdk with `{sys.executable} -m pip install --force-reinstall "
            f"rerun-sdk=={version('rerun-sdk')}`, or set RERUN_CLI_PATH to a rerun executable")


def how_to_open(path: str | Path) -> str:
    """"open with: COMMAND" naming the viewer by its full path, so the line works as printed in any
    shell; or what to do when there is no viewer."""
    executable = find_executable()
    return _not_found() if executable is None else "open with: " + shlex.join([str(executable), str(path)])


def send(path: str | Path, url: str = DEFAULT_URL, *, timeout: float = SEND_TIMEOUT) -> None:
    """Stream the saved recording `path` to the viewer at `url`, from a child process that is killed
    after `timeout` seconds: a stream rerun cannot finish stays in that process, not in this one
    (where it would also hold up the exit). ViewerError when nothing listens at `url`, or it did
    not take the recording in time."""
    if not listening(url):
        raise ViewerError(f"no rerun viewer at {url} (nothing accepts connections there; start one with "
                          f"`{shlex.quote(str(find_executable() or 'rerun'))}`, or fly with --spawn)")
    try:
        done = subprocess.run([sys.executable, "-c", _FORWARD, url, str(path), str(timeout)], stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise ViewerError(f"no rerun viewer at {url} took the recording within {timeout:g} s (something listens "
                          "there but does not answer); gave up") from None
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        raise ViewerError(f"streaming to the rerun viewer at {url} failed: {lines[-1] if lines else 'no message'}")


# The child of `send`: the file's own recording (same id, blueprint included) to a gRPC sink, then
# out without rerun's exit handler, which can wait on an unanswered stream for ever.
_FORWARD = """
import os, sys
import rerun as rr
from rerun.chunk import RrdReader

url, path, timeout = sys.argv[1], sys.argv[2], float(sys.argv[3])
try:
    recording = RrdReader(path).recordings()[0]
    stream = rr.RecordingStream(recording.application_id, recording_id=recording.recording_id)
    stream.set_sinks(rr.GrpcSink(url))
    rr.log_file_from_path(path, recording=stream)
    stream.flush(timeout_sec=timeout)
    stream.disconnect()
except Exception as error:
    print(error, file=sys.stderr, flush=True)
    os._exit(1)
os._exit(0)
"""


def open_recording(path: str | Path, *, port: int = DEFAULT_PORT, wait: float = SPAWN_WAIT) -> str:
    """Open the saved recording `path` in a new viewer window, or hand it to the viewer already
    listening on `port` (what rerun's command does then); returns what happened. ViewerError when
    there is no viewer, no display for its window, or it exits with an error within `wait` s."""
    executable = find_executable()
    if executable is None:
        raise ViewerError(_not_found())
    running = listening(f"rerun+http://127.0.0.1:{port}/proxy")
    no_display = sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if no_display and not running:
        raise ViewerError("cannot open a rerun viewer window: there is no display (DISPLAY and WAYLAND_DISPLAY "
                          "are unset)")
    with tempfile.TemporaryFile() as errors:
        process = subprocess.Popen([str(executable), "--port", str(port), str(path)], stdin=subprocess.DEVNULL,
                                   stdout=subprocess.DEVNULL, stderr=errors, start_new_session=True)
        try:
            code = process.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            return f"opened in a new rerun viewer (pid {process.pid})"
        if code == 0:
            return f"sent to the rerun viewer already running on port {port}"
        errors.seek(0)
        lines = [line for line in errors.read().decode(errors="replace").splitlines() if "error" in line.lower()]
    raise ViewerError(f"the rerun viewer {executable} exited with status {code}: {lines[-1] if lines else 'no message'}")
