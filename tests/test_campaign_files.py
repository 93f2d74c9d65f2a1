"""A campaign's files cannot be silently corrupted: chunks that are not what was written are set
aside and flown again, a finished file is trusted only with its checksum, one campaign at a time
writes a target, and the command refuses what it cannot fly or write before anything is written."""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import hashlib
import importlib.util
import io
import json
import os
import pathlib
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import warnings

import pyarrow.parquet as pq
import pytest

from mjheli import cli
from mjheli.campaigns import campaign
from mjheli.campaigns.campaign import Campaign, checksum_path, lock_path, partial_directory, run_campaign
from mjheli.campaigns.envelope import Envelope
from mjheli.control.design import DESIGNS
from mjheli.errors import InputError, ResultsError
from mjheli.recording import files

# Three chunks of four flights, two designs each: a second of flight per row.
TINY = Campaign(flights=12, seed=3, designs=("derived", "paper"), duration=1.0, cross_check=0.0, chunk_size=4)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """TINY flown without interruption: the bytes every resumed run must write."""
    path = tmp_path_factory.mktemp("whole") / "whole.parquet"
    run_campaign(TINY, path, progress=False)
    return path


def _flown_chunks(monkeypatch) -> list[int]:
    """The chunks fly_chunk flies from now on, in the order flown."""
    real, flown = campaign.fly_chunk, []
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: flown.append(task.index) or real(task))
    return flown


def _interrupted(path, monkeypatch, chunks: int = 2) -> pathlib.Path:
    """TINY run until `chunks` chunks are on disk, then interrupted; its partial directory."""
    real = campaign.fly_chunk

    def stop(task):
        if task.index >= chunks:
            raise KeyboardInterrupt
        return real(task)

    with monkeypatch.context() as patch:
        patch.setattr(campaign, "fly_chunk", stop)
        with pytest.raises(KeyboardInterrupt):
            run_campaign(TINY, path, progress=False)
    return partial_directory(path)


def _resumed(path):
    """TINY run on `path`: its table and the CampaignWarnings it gave, in order."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        table = run_campaign(TINY, path, progress=False)
    return table, [str(w.message) for w in caught if issubclass(w.category, campaign.CampaignWarning)]


def _set_aside(directory, index: int, reason: str, *names: str) -> str:
    """The pattern of the note on chunk `index` set aside as `names`, and of the one on the directory kept for them."""
    where = re.escape(str(directory))
    return (rf"partial result {where}/chunk-{index:06d}.parquet cannot be trusted \({reason}\): set aside as "
            rf"{re.escape(' and '.join(names))}; flying its chunk again\n"
            rf"the results are complete; {where} is kept for what else it holds \({re.escape(', '.join(sorted(names)))}\): "
            "look at it, then delete it")


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    return pid


# --- chunks that are not what was written ---------------------------------------------------------


def test_flipped_bytes_in_a_chunk_are_set_aside_and_the_chunk_flown_again(whole, tmp_path, monkeypatch):
    """A flipped byte that still reads as Parquet (the review's final_z of 117718.1 m): without its
    checksum it would be merged in. It is set aside, said so, and only its chunk flies again."""
    path = tmp_path / "flipped.parquet"
    directory = _interrupted(path, monkeypatch)
    chunk = directory / "chunk-000001.parquet"
    written = chunk.read_bytes()
    original = pq.read_table(chunk)
    for position in range(len(written) // 4, len(written)):  # the first flip, past the header, that still reads
        flipped = bytearray(written)
        flipped[position] ^= 0x40
        chunk.write_bytes(bytes(flipped))
        with contextlib.suppress(Exception):
            if pq.read_table(chunk).num_rows == original.num_rows and not pq.read_table(chunk).equals(original):
                break
    else:
        pytest.fail("no flip of a byte kept the chunk readable")
    flown = _flown_chunks(monkeypatch)
    _, notes = _resumed(path)
    assert re.fullmatch(_set_aside(directory, 1, "its SHA-256 is not the one recorded when it was written",
                                   "chunk-000001.parquet.bad", "chunk-000001.json.bad"), "\n".join(notes)), notes
    assert flown == [1, 2]
    assert path.read_bytes() == whole.read_bytes()
    assert (directory / "chunk-000001.parquet.bad").read_bytes() == bytes(flipped)
    assert sorted(p.name for p in directory.iterdir()) == ["chunk-000001.json.bad", "chunk-000001.parquet.bad"]


@pytest.mark.parametrize("with_record", [False, True])
def test_a_chunk_copied_over_another_is_set_aside(with_record, whole, tmp_path, monkeypatch):
    """Chunk 1 copied over chunk 0 (flights 4-7 twice in the review's file): its checksum, or with
    its record copied too, the record's flights, give it away."""
    path = tmp_path / "copied.parquet"
    directory = _interrupted(path, monkeypatch)
    shutil.copy(directory / "chunk-000001.parquet", directory / "chunk-000000.parquet")
    if with_record:
        shutil.copy(directory / "chunk-000001.json", directory / "chunk-000000.json")
    reason = r"its record is not this chunk's \(it differs in: flights\)" if with_record else "its SHA-256 is not the one recorded.*"
    flown = _flown_chunks(monkeypatch)
    table, notes = _resumed(path)
    assert re.fullmatch(_set_aside(directory, 0, reason, "chunk-000000.parquet.bad", "chunk-000000.json.bad"), "\n".join(notes)), notes
    assert flown == [0, 2]
    assert table["flight"].to_pylist() == [flight for flight in range(12) for _ in range(2)]
    assert path.read_bytes() == whole.read_bytes()


def test_a_short_valid_chunk_with_a_matching_record_is_refused_by_its_rows(whole, tmp_path, monkeypatch):
    """A valid Parquet file of three rows whose record vouches for it (its checksum, this campaign,
    the chunk's flights): the rows themselves are checked, so no short file is taken as complete."""
    path = tmp_path / "short.parquet"
    directory = _interrupted(path, monkeypatch)
    chunk, record = directory / "chunk-000000.parquet", directory / "chunk-000000.json"
    pq.write_table(pq.read_table(chunk).slice(0, 3), chunk)
    forged = {**json.loads(record.read_text()), "sha256": hashlib.sha256(chunk.read_bytes()).hexdigest()}
    record.write_text(json.dumps(forged))
    _, notes = _resumed(path)
    assert re.fullmatch(_set_aside(directory, 0, r"it holds 3 rows, not 8 \(4 flights x 2 designs\)",
                                   "chunk-000000.parquet.bad", "chunk-000000.json.bad"), "\n".join(notes)), notes
    assert path.read_bytes() == whole.read_bytes()


def test_the_finished_file_of_another_run_as_a_chunk_is_set_aside(whole, tmp_path, monkeypatch):
    path = tmp_path / "foreign.parquet"
    directory = _interrupted(path, monkeypatch)
    shutil.copy(whole, directory / "chunk-000000.parquet")
    table, notes = _resumed(path)
    assert re.fullmatch(_set_aside(directory, 0, "its SHA-256 .*", "chunk-000000.parquet.bad", "chunk-000000.json.bad"),
                        "\n".join(notes)), notes
    assert table.num_rows == 24 and path.read_bytes() == whole.read_bytes()
    assert (directory / "chunk-000000.parquet.bad").read_bytes() == whole.read_bytes()


def test_a_chunk_without_its_record_is_set_aside_and_a_record_without_its_chunk_is_flown(whole, tmp_path, monkeypatch):
    """The record is written before its chunk: a kill between the two leaves a record alone, which is
    a chunk not flown yet; a chunk alone was not written by a campaign and is not trusted."""
    path = tmp_path / "records.parquet"
    directory = _interrupted(path, monkeypatch)
    (directory / "chunk-000000.json").unlink()
    (directory / "chunk-000001.parquet").unlink()
    flown = _flown_chunks(monkeypatch)
    _, notes = _resumed(path)
    assert re.fullmatch(_set_aside(directory, 0, "it has no record chunk-000000.json", "chunk-000000.parquet.bad"),
                        "\n".join(notes)), notes
    assert flown == [0, 1, 2]
    assert path.read_bytes() == whole.read_bytes()


def test_a_second_damaged_copy_is_kept_beside_the_first(tmp_path, monkeypatch):
    path = tmp_path / "twice.parquet"
    directory = _interrupted(path, monkeypatch, chunks=1)
    for attempt in ("first", "second"):
        (directory / "chunk-000000.parquet").write_bytes(attempt.encode())
        with pytest.warns(campaign.CampaignWarning, match="chunk-000000.parquet cannot be trusted .* set aside as "
                          rf"chunk-000000.parquet.bad{'' if attempt == 'first' else '-2'} "):
            _interrupted(path, monkeypatch, chunks=1)
    assert (directory / "chunk-000000.parquet.bad").read_bytes() == b"first"
    assert (directory / "chunk-000000.parquet.bad-2").read_bytes() == b"second"


# --- the finished file and its checksum ------------------------------------------------------------


def test_a_finished_file_with_flipped_bytes_is_not_complete(whole, tmp_path, monkeypatch):
    """The review's finished --out with flipped bytes "flies nothing": now it is refused, naming the
    file and what to do, and left as it is."""
    path = tmp_path / "finished.parquet"
    shutil.copy(whole, path)
    shutil.copy(checksum_path(whole), checksum_path(path))
    assert run_campaign(TINY, path, progress=False).num_rows == 24  # its own checksum: complete
    damaged = bytearray(path.read_bytes())
    damaged[64] ^= 0x01  # in the first column's data
    path.write_bytes(bytes(damaged))
    assert pq.read_schema(path).metadata[campaign.METADATA_KEY] == pq.read_schema(whole).metadata[campaign.METADATA_KEY]
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew into a damaged file"))
    with pytest.raises(ResultsError, match=rf"{path} holds this campaign's results but does not match its checksum in "
                       rf"{checksum_path(path)}.*delete it and run the campaign again"):
        run_campaign(TINY, path, progress=False)
    checksum_path(path).unlink()
    with pytest.raises(ResultsError, match="but has no readable checksum"):
        run_campaign(TINY, path, progress=False)
    assert path.read_bytes() == bytes(damaged) and not partial_directory(path).exists() and not lock_path(path).exists()


def test_a_kill_between_the_file_and_its_checksum_is_mended_by_the_partial_results(whole, tmp_path, monkeypatch):
    path = tmp_path / "unchecked.parquet"

    def killed(out):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(campaign, "checksum_path", killed)
        with pytest.raises(KeyboardInterrupt):
            run_campaign(TINY, path, progress=False)
    assert path.read_bytes() == whole.read_bytes() and not checksum_path(path).exists()
    flown = _flown_chunks(monkeypatch)
    run_campaign(TINY, path, progress=False)
    assert flown == [] and path.read_bytes() == whole.read_bytes()
    assert checksum_path(path).read_text() == checksum_path(whole).read_text().replace("whole.parquet", path.name)
    assert not partial_directory(path).exists()


# --- one campaign at a time ------------------------------------------------------------------------


def test_a_second_campaign_on_the_same_target_is_refused_naming_the_first(tmp_path, monkeypatch):
    path = tmp_path / "busy.parquet"
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew a campaign that another one is writing"))
    with campaign._locked(path):
        assert json.loads(lock_path(path).read_text()) == {"pid": os.getpid(), "host": socket.gethostname()}
        with pytest.raises(ResultsError, match=rf"another campaign is writing {path}: {lock_path(path)} is held by process "
                           rf"{os.getpid()} on {socket.gethostname()}; wait for it to finish, or stop it"):
            run_campaign(TINY, path, progress=False)
        assert not partial_directory(path).exists()
    assert not lock_path(path).exists()


def test_the_lock_of_a_killed_campaign_is_taken_over_saying_so(whole, tmp_path):
    path = tmp_path / "orphan.parquet"
    dead = _dead_pid()
    lock_path(path).write_text(json.dumps({"pid": dead, "host": socket.gethostname()}))
    _, notes = _resumed(path)
    assert notes == [f"taking over {lock_path(path)}, left by process {dead} on {socket.gethostname()}, which has stopped"]
    assert path.read_bytes() == whole.read_bytes() and not lock_path(path).exists()


# --- names and temporary files ---------------------------------------------------------------------


def test_a_255_byte_name_is_written_and_the_results_name_leaves_room_for_its_partial_directory(tmp_path):
    longest = "é" * 100 + "x" * 55  # 255 bytes in UTF-8: the longest name Linux takes
    assert len(longest.encode()) == 255
    target = files.check_target(tmp_path / longest)
    files.replace_whole(target, b"whole", verify=lambda temporary: None)
    assert [p.name for p in tmp_path.iterdir()] == [longest] and target.read_bytes() == b"whole"
    fits = "r" * (255 - len(".partial"))
    run_campaign(dataclasses.replace(TINY, flights=1, chunk_size=1), tmp_path / fits, progress=False)
    assert checksum_path(tmp_path / fits).exists()
    with pytest.raises(ResultsError, match=r"would be a name too long for the file system; give the results a name of at most "
                       r"247 bytes"):
        run_campaign(TINY, tmp_path / (fits + "r"), progress=False)


def test_a_killed_writers_temporary_files_go_at_the_next_write_of_the_same_target(tmp_path):
    target = tmp_path / "f.rrd"
    stem = f".f.rrd.{files._HOST}"
    dead, alive = tmp_path / f"{stem}-{_dead_pid()}.k1ll3d_x.part", tmp_path / f"{stem}-{os.getpid()}.w0rk1ng_.part"
    other_target = tmp_path / f".g.rrd.{files._HOST}-{_dead_pid()}.k1ll3d_x.part"
    other_host = tmp_path / f".f.rrd.0000beef-{_dead_pid()}.k1ll3d_x.part"
    for path in (dead, alive, other_target, other_host):
        path.write_bytes(b"half a file")
    files.replace_whole(target, b"whole", verify=lambda temporary: None)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (target, alive, other_target, other_host))


def test_a_results_path_ending_in_a_separator_is_refused(tmp_path, capsys):
    (tmp_path / "sub").mkdir()
    for out in (f"{tmp_path}/missing/", f"{tmp_path}/sub/", f"{tmp_path}/sub"):
        assert cli.main(["campaign", "--flights", "2", "--duration", "0.2", "--out", out]) == 2
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and f"cannot write the results to {out!r}" in err, err
    assert [p.name for p in tmp_path.iterdir()] == ["sub"] and list((tmp_path / "sub").iterdir()) == []


def test_a_read_only_partial_directory_holding_every_chunk_ends_in_one_line(whole, tmp_path, monkeypatch, capsys):
    """Root may remove files anywhere, so the read-only directory is unlink() refusing: the results
    are written and checked, the chunks stay, and one line says what is left where."""
    out = tmp_path / "ro.parquet"
    write = campaign._write

    def killed_before_the_results(path, data, verify):
        if path == out:
            raise KeyboardInterrupt
        write(path, data, verify)

    with monkeypatch.context() as patch:  # every chunk flown, the results not yet written
        patch.setattr(campaign, "_write", killed_before_the_results)
        with pytest.raises(KeyboardInterrupt):
            run_campaign(TINY, out, progress=False)
    directory = partial_directory(out)
    kept = sorted(p.name for p in directory.iterdir())
    unlink = pathlib.Path.unlink

    def read_only(self, missing_ok=False):
        if self.parent == directory:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return unlink(self, missing_ok=missing_ok)

    monkeypatch.setattr(pathlib.Path, "unlink", read_only)
    arguments = ["campaign", "--flights", "12", "--seed", "3", "--design", "derived,paper", "--duration", "1",
                 "--cross-check", "0", "--chunk-size", "4", "--out", str(out)]
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew a chunk that was on disk"))
    assert cli.main(arguments) == 1
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert f"the results are complete in {out}, but its partial results in {directory} cannot be removed (Permission denied)" in err
    assert out.read_bytes() == whole.read_bytes() and sorted(p.name for p in directory.iterdir()) == kept
    monkeypatch.undo()
    assert run_campaign(TINY, out, progress=False).num_rows == 24  # complete: checked, not flown again


# --- refused before anything is written ------------------------------------------------------------


def test_a_campaign_refused_while_it_is_prepared_leaves_nothing_behind(tmp_path):
    """Parameters the model refuses show only once the flights are drawn: the campaign is refused
    before its partial directory exists, so the corrected one is not blocked as "another campaign"."""
    out = tmp_path / "refused.parquet"
    refused = dataclasses.replace(TINY, envelope=Envelope(start={}, parameters={"I_zz": (5.0, 5.0)}))
    with pytest.raises(InputError, match="narrow the spreads"):
        run_campaign(refused, out, progress=False)
    assert list(tmp_path.iterdir()) == []
    assert run_campaign(TINY, out, progress=False).num_rows == 24


def test_the_key_of_a_new_partial_directory_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """A full disk while campaign.json is written leaves no partial directory to block later runs."""
    out = tmp_path / "full.parquet"

    def full_disk(target, data, *, verify):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with monkeypatch.context() as patch:
        patch.setattr(campaign, "replace_whole", full_disk)
        with pytest.raises(ResultsError, match=r"cannot write the results .*campaign.json: No space left on device"):
            run_campaign(TINY, out, progress=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--flights", "1e12"], "expected a whole number"),
        (["--flights", "1000000000000"], "flights = 1,000,000,000,000 is more than the 10,000,000 a campaign flies"),
        (["--flights", "10000000", "--design", "all", "--duration", "40"],
         rf"10,000,000 flights x {len(DESIGNS)} design\(s\) x 40 s is {re.escape(f'{1e7 * len(DESIGNS) * 40:.2g}')} s of flight, "
         r"more than the 1e\+09 s"),
        (["--condition", "wind_direction=-1e308:1e308"], r"range of wind_direction = \[-1e\+308, 1e\+308\]: the range is wider"),
        (["--condition", "wind_direction=-10:10"], r"wind_direction = \[-10, 10\] rad: it must lie within \[-6.28319, 6.28319\] rad"),
        (["--condition", "wind_speed=0:100"], r"range of wind_speed = \[0, 100\] m/s: it must lie within \[0, 60\] m/s"),
        (["--range", "u=-1e308:1e308"], "wider than the floating-point numbers can span"),
        (["--range", "phi=-1e6:1e6"], r"must lie within \[-6.28319, 6.28319\] rad"),
        (["--spread", "m=0:1e300"], r"a factor 1 \+ x of at most 10"),
        (["--spread", "I_zz=5:5", "--range", "u=0:0"], r"flight 0 \(I_zz x 6\).*narrow the spreads"),
        (["--scheduler", "foo"], "expected a Dask scheduler's address such as tcp://HOST:8786"),
        (["--scheduler", "tcp://127.0.0.1:99999"], "a port from 1 to 65535"),
        (["--turbulence", "gale"], "invalid choice"),
    ],
)
def test_the_command_refuses_what_it_cannot_fly_in_one_line_with_exit_2(arguments, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew a refused campaign"))
    with pytest.raises(SystemExit) as raised:
        cli.main(["campaign", "--duration", "1", *arguments])
    assert raised.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert re.search(message, err), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("option", "target", "reason"),
    [
        ("--figures", "a-file", "it exists and is not a directory"),
        ("--figures", "missing/figures", "does not exist"),
        ("--record-worst", "a-file", "it exists and is not a directory"),
        ("--record-worst", "missing/worst", "does not exist"),
    ],
)
def test_figure_and_recording_directories_are_checked_before_flying(option, target, reason, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file").write_text("")
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew with nowhere to put the output"))
    assert cli.main(["campaign", "--flights", "2", "--duration", "0.2", option, target]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert f"mjheli campaign: {option}: cannot write" in err and reason in err and err.rstrip().endswith("nothing was flown")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_a_read_only_figures_directory_is_refused(tmp_path, monkeypatch, capsys):
    """Root may write anywhere, so read-only is os.access saying no."""
    figures = tmp_path / "figures"
    figures.mkdir()
    access = os.access
    monkeypatch.setattr(os, "access", lambda path, mode, **k: pathlib.Path(path) != figures and access(path, mode, **k))
    assert cli.main(["campaign", "--flights", "2", "--out", str(tmp_path / "r.parquet"), "--figures", str(figures)]) == 2
    assert f"directory {figures} is not writable" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures"]


def test_figures_without_matplotlib_name_the_extra_before_flying(tmp_path, monkeypatch, capsys):
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *rest: None if name == "matplotlib" else find_spec(name, *rest))
    assert cli.main(["campaign", "--flights", "2", "--out", str(tmp_path / "r.parquet"), "--figures", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err == 'mjheli campaign: --figures needs matplotlib: pip install "mjheli[figures]"; nothing was flown\n'
    assert list(tmp_path.iterdir()) == []


def test_the_command_flies_turbulence_from_each_flights_own_wind(tmp_path):
    out = tmp_path / "windy.parquet"
    with contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["campaign", "--flights", "2", "--duration", "1", "--cross-check", "0", "--worst", "0",
                         "--condition", "wind_speed=2:6", "--turbulence", "wind", "--out", str(out)])
    assert code == 0
    table = pq.read_table(out)
    assert table.num_rows == 2 and len(set(table["turbulence_seed"].to_pylist())) == 2
    assert json.loads(pq.read_schema(out).metadata[campaign.METADATA_KEY])["turbulence"] == "wind"


def test_the_envelope_help_names_the_conditions_table(capsys):
    with pytest.raises(SystemExit):
        cli.main(["campaign", "--help"])
    assert "[start], [parameters] and [conditions]" in " ".join(capsys.readouterr().out.split())


def test_the_first_campaign_says_it_compiles_its_kernel_when_other_kernels_are_cached(tmp_path):
    """After `mjheli fly` the cache is not empty, but the campaign's batch kernel is not in it: the
    first campaign compiles for about a minute and says so."""
    from mjheli.flights.closed_loop import fly_batch_kernel
    from mjheli.physics.compiled import compile_notice

    (tmp_path / "plants_0").mkdir()
    (tmp_path / "plants_0" / "reference.rk4_steps-76.py311.nbi").write_text("")
    assert compile_notice(tmp_path) is None
    assert compile_notice(tmp_path, kernel=fly_batch_kernel).startswith("mjheli: compiling the physics kernels, once")
    (tmp_path / "plants_0" / "closed_loop.fly_batch_kernel-143.py311.nbi").write_text("")
    assert compile_notice(tmp_path, kernel=fly_batch_kernel) is None


def test_the_command_prints_the_compile_notice_of_its_kernel(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "compile_notice", lambda cache=None, kernel=None: None if kernel is None else f"notice: {kernel.__name__}")
    arguments = ["campaign", "--flights", "1", "--duration", "0.2", "--cross-check", "0", "--out", str(tmp_path / "r.parquet")]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(arguments) == 0
    assert capsys.readouterr().err == "notice: fly_batch_kernel\n"


@pytest.mark.slow  # separate processes
def test_two_commands_on_the_same_results_at_once_and_a_killed_ones_lock(tmp_path):
    """The second command is refused in one line naming the first's process, which flies on; once
    the first is killed, its lock is taken over, saying so, and the results are the same."""
    out = tmp_path / "shared.parquet"
    command = [sys.executable, "-m", "mjheli.cli", "campaign", "--flights", "400", "--chunk-size", "50", "--worst", "0",
               "--out", str(out)]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while not list(partial_directory(out).glob("chunk-*.parquet")) and first.poll() is None:
            time.sleep(0.05)
        second = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert second.returncode == 1
        assert second.stderr == (f"mjheli campaign: another campaign is writing {out}: {lock_path(out)} is held by process "
                                 f"{first.pid} on {socket.gethostname()}; wait for it to finish, or stop it\n")
        os.kill(first.pid, signal.SIGKILL)
    finally:
        first.kill()
        first.wait()
    assert lock_path(out).exists() and not out.exists()
    third = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert third.returncode == 0, third.stderr
    assert third.stderr == (f"mjheli campaign: taking over {lock_path(out)}, left by process {first.pid} on "
                            f"{socket.gethostname()}, which has stopped\n")
    whole = tmp_path / "whole.parquet"
    subprocess.run([*command[:-1], str(whole)], check=True, capture_output=True, timeout=300)
    assert out.read_bytes() == whole.read_bytes() and not lock_path(out).exists()
