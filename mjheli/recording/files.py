"""Where recordings go: checking a target before a flight, and replacing a file whole or not at all.

No rerun here (the `mjheli` command checks its `--save` path before it flies, without paying for
rerun's import); `mjheli.recording.flight_recording` encodes the bytes and says how to read them back.

A file is written as a hidden temporary file beside its target, ``.NAME.HOST-PID.XXXXXXXX.part``
(NAME shortened with a digest where the whole would not fit the file system's name limit), and
renamed onto it. HOST and PID name the writer, so that the temporary files of a writer that was
killed on this machine are removed at the next write of the same target.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import socket
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from mjheli.errors import RecordingError

_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]  # short, and the same on every run of this machine
_NAME_MAX = 255  # where the file system does not say (POSIX's smallest is 14, Linux and macOS have 255)
_BEYOND_STEM = len(".." + _HOST + "-4194304.XXXXXXXX.part")  # a temporary name less its NAME part, with the largest Linux pid
_DIGEST = 16  # hex digits of the digest that stands for the end of a shortened NAME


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
        else:
            reason = _cannot_create_in(directory, target.name)
    if reason is not None:
        raise RecordingError(f"cannot write {what} to {text!r}: {reason}")
    return target


def check_directory(path: str | Path, what: str) -> Path:
    """The directory `path` names, once it is clear that `what` can be written in it: an existing
    directory where files can be created, or a new one whose parent is (it is not created here).
    Raises RecordingError naming the path and the reason."""
    text = str(path)
    directory = Path(os.path.realpath(text)) if text else None
    if directory is None:
        reason = "the path is empty"
    elif directory.is_dir():
        reason = _cannot_create_in(directory, "probe")
    elif directory.exists():
        reason = "it exists and is not a directory"
    else:
        reason = _cannot_create_in(directory.parent, directory.name)
    if reason is not None:
        raise RecordingError(f"cannot write {what} to {text!r}: {reason}")
    return directory


def _cannot_create_in(directory: Path, name: str) -> str | None:
    """Why a file `name` cannot be created in `directory`, or None when it can."""
    if not directory.exists():
        return f"directory {directory} does not exist"
    if not directory.is_dir():
        return f"{directory} is not a directory"
    if not os.access(directory, os.W_OK | os.X_OK):
        return f"directory {directory} is not writable"
    try:  # where access() says yes but creating fails: /proc, /sys, read-only mounts, quotas
        fd, probe = _temporary(directory / name)
    except OSError as error:
        return f"cannot create a file in {directory}: {error.strerror or error}"
    os.close(fd)
    os.unlink(probe)
    return None


def replace_whole(target: Path, data: bytes, *, verify: Callable[[str], None]) -> None:
    """`data` into a temporary file beside `target` (same file system, so the rename is atomic),
    synced and checked by `verify(temporary path)`, then renamed onto `target`; the temporary file
    goes on any failure, and so do those of writers of `target` killed earlier on this machine."""
    _remove_stale_temporaries(target)
    fd, temporary = _temporary(target)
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


def name_max(directory: Path) -> int:
    """The longest file name, in bytes, that `directory`'s file system takes."""
    try:
        return os.pathconf(directory, "PC_NAME_MAX")
    except (OSError, ValueError):
        return _NAME_MAX


def _stem(target: Path) -> str:
    """The NAME part of `target`'s temporary files: its name, or where a temporary name would be
    too long for the file system, as much of it as fits and a digest of the whole."""
    limit = name_max(target.parent)
    name = os.fsencode(target.name)
    if len(name) + _BEYOND_STEM <= limit:
        return target.name
    kept = name[: max(0, limit - _BEYOND_STEM - _DIGEST - 1)]
    return os.fsdecode(kept) + "~" + hashlib.sha256(name).hexdigest()[:_DIGEST]


def _temporary(target: Path) -> tuple[int, str]:
    """A new temporary file for `target` (mkstemp's: only this process can read it), opened."""
    return tempfile.mkstemp(prefix=f".{_stem(target)}.{_HOST}-{os.getpid()}.", suffix=".part", dir=target.parent)


def _remove_stale_temporaries(target: Path) -> None:
    """Remove `target`'s temporary files whose writer, a process of this machine, is gone."""
    pattern = re.compile(re.escape(f".{_stem(target)}.{_HOST}-") + r"(\d{1,7})\.[a-z0-9_]+\.part")
    with contextlib.suppress(OSError), os.scandir(target.parent) as entries:
        for entry in entries:
            match = pattern.fullmatch(entry.name)
            if match and not _running(int(match[1])):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _running(pid: int) -> bool:
    """Whether process `pid` of this machine exists (perhaps another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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
