"""Where recordings go: checking a target before a flight, and replacing a file whole or not at all.

No rerun here (the `mjheli` command checks its `--save` path before it flies, without paying for
rerun's import); `mjheli.recording.flight_recording` encodes the bytes and says how to read them back.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from mjheli.errors import RecordingError


def check_target(path: str | Path, what: str = "the recording") -> Path:
    """The file `path` names, once it is clear that `what` can be written there: not empty,
    not a directory or a device, in an existing directory where files can be created. Raises
    RecordingError naming the path and the reason; run it before a flight so none is lost."""
    text = str(path)
    reason = None
    if not text:
        reason = "the path is empty"
    elif text.endswith(("/", os.sep)):
        reason = "the path names a directory"
    else:
        target = Path(os.path.realpath(text))  # through a link: the file it points to is replaced
        directory = target.parent
        if target.is_dir():
            reason = "it is a directory"
        elif target.exists() and not target.is_file():
            reason = "it exists and is not a regular file"
        elif not directory.exists():
            reason = f"directory {directory} does not exist"
        elif not directory.is_dir():
            reason = f"{directory} is not a directory"
        elif not os.access(directory, os.W_OK | os.X_OK):
            reason = f"directory {directory} is not writable"
        else:
            try:  # where access() says yes but creating fails: /proc, /sys, read-only mounts, quotas
                fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=directory)
            except OSError as error:
                reason = f"cannot create a file in {directory}: {error.strerror or error}"
            else:
                os.close(fd)
                os.unlink(probe)
    if reason is not None:
        raise RecordingError(f"cannot write {what} to {text!r}: {reason}")
    return target


def replace_whole(target: Path, data: bytes, *, verify: Callable[[str], None]) -> None:
    """`data` into a temporary file beside `target` (same file system, so the rename is atomic),
    synced and checked by `verify(temporary path)`, then renamed onto `target`; the temporary file
    goes on any failure."""
    fd, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    try:
        try:
            os.fchmod(fd, stat.S_IMODE(target.stat().st_mode) if target.exists() else _default_mode())
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        verify(temporary)
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    _sync_directory(target.parent)


def _default_mode() -> int:
    """The permissions open() would give a new file: 0o666 less the umask (mkstemp makes 0o600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _write_all(fd: int, data: bytes) -> None:
    """All of `data` to the file descriptor `fd`, however the kernel splits the writes."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _sync_directory(directory: Path) -> None:
    """Make the rename durable (POSIX); where a directory cannot be opened, the rename stands anyway."""
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
