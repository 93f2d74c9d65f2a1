"""Compiled physics: the kernels compiled and run as plain Python agree, the compiled closed loop
is the Python loop, and batches of flights give what single flights give."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mjheli.plants.mujoco
from mjheli import R50, MujocoPlant, ReferenceModel, trim
from mjheli.control.controller import HoverController
from mjheli.errors import EulerSingularityError, InputError
from mjheli.flights.batch import fly_batch
from mjheli.flights.flight import SCENARIOS, fly, initial_state, saturation_share, time_to_hover

PROBE = Path(__file__).with_name("kernel_probe.py")
CASES = sorted(SCENARIOS)


def _probe(disable_jit: bool) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    run = subprocess.run([sys.executable, str(PROBE)], capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.mark.slow
def test_compiled_and_plain_python_kernels_agree_to_1e_12():
    """The same functions run compiled and with NUMBA_DISABLE_JIT=1 (separate processes): rotor
    outputs and derivatives at random states, and whole 1 s trajectories of both plants."""
    compiled, plain = _probe(False), _probe(True)
    assert compiled["jit_disabled"] is False and plain["jit_disabled"] is True
    for key in ("rotor", "derivatives", "reference_1s", "mujoco_1s"):
        a, b = np.array(compiled[key]), np.array(plain[key])
        assert a.shape == b.shape and a.size > 100, key
        scale = np.maximum(np.abs(a), 1.0)
        assert np.max(np.abs(a - b) / scale) < 1e-12, key


@pytest.mark.slow
def test_agreement_checks_pass_with_the_jit_disabled():
    """The suite's model-agreement and equation checks (marker `agreement`), run uncompiled."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-m", "agreement", "-p", "no:cacheprovider", str(Path(__file__).parent)],
        capture_output=True, text=True, env=env, timeout=900,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert " passed" in run.stdout and " failed" not in run.stdout


class PythonLoopReference(ReferenceModel):
    """The reference model flown by fly()'s Python loop (fly compiles only for ReferenceModel itself)."""


@pytest.fixture(scope="module")
def derived():
    return HoverController("derived")


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_compiled_closed_loop_is_the_python_loop(derived, case):
    """Table 11.5: the compiled flight equals the Python-loop flight to 1e-9 in every state, and
    gives the same time to hover; case 5 stops at the Euler singularity on both."""
    start = initial_state(SCENARIOS[case].offsets)
    if case == 5:
        for plant in (ReferenceModel(), PythonLoopReference()):
            with pytest.raises(EulerSingularityError):
                fly(plant, derived, start, 30.0)
        return
    compiled = fly(ReferenceModel(), derived, start, 30.0, scenario=case)
    python = fly(PythonLoopReference(), derived, start, 30.0, scenario=case)
    np.testing.assert_allclose(compiled.state, python.state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.applied, python.applied, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.estimate, python.estimate, rtol=0, atol=1e-9)
    assert time_to_hover(compiled) == time_to_hover(python) < SCENARIOS[case].report_time_s
    assert compiled.plant == python.plant == "reference"


@pytest.fixture(scope="module")
def ten_cases():
    return np.array([initial_state(SCENARIOS[case].offsets) for case in CASES])


@pytest.mark.slow
def test_a_batch_of_the_ten_cases_is_ten_single_flights(derived, ten_cases):
    batch = fly_batch(ten_cases, 30.0, "derived", record=[0])
    for index, case in enumerate(CASES):
        if case == 5:
            assert batch.outcome[index] == "singular" and np.isnan(batch.time_to_hover[index])
            continue
        single = fly(ReferenceModel(), derived, ten_cases[index], 30.0)
        assert batch.outcome[index] == "hover"
        assert batch.time_to_hover[index] == time_to_hover(single)
        np.testing.assert_allclose(batch.final[index], single.state[-1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.largest[index], np.abs(single.state).max(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.saturation[index], list(saturation_share(single).values()), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(batch.trajectories[0].state[-1], batch.final[0])


def test_a_diverging_flight_is_reported_and_the_others_still_fly(ten_cases):
    starts = ten_cases[[9, 9, 9]].copy()
    starts[1, 5] = 1e4  # w = 10 km/s: the rotor model has no answer
    batch = fly_batch(starts, 2.0)
    assert batch.outcome[0] == batch.outcome[2] == "hover"
    assert batch.outcome[1] in ("rotor", "diverged", "singular") and batch.failed_at[1] == 0.0
    assert np.isnan(batch.failed_at[0]) and batch.time_to_hover[0] == batch.time_to_hover[2]


def test_each_flight_flies_its_own_parameter_file(ten_cases):
    """Per-flight parameters reach the kernels as arrays (no recompilation): a heavier R-50 in
    one batch flies as it flies alone."""
    heavy = R50.replace(m=50.0)
    start = initial_state(SCENARIOS[10].offsets, heavy)
    batch = fly_batch(np.array([ten_cases[9], start]), 2.0, "derived", [R50, heavy])
    alone = fly(ReferenceModel(heavy), HoverController("derived", heavy), start, 2.0)
    np.testing.assert_allclose(batch.final[1], alone.state[-1], rtol=0, atol=1e-12)
    assert np.abs(batch.final[1] - batch.final[0]).max() > 1e-6


def test_batch_arguments_are_checked(ten_cases):
    with pytest.raises(InputError, match="one per flight"):
        fly_batch(ten_cases[:3], 1.0, params=[R50, R50])
    with pytest.raises(InputError, match="plant must be"):
        fly_batch(ten_cases[:1], 1.0, plant="simulink")
    with pytest.raises(InputError, match="duration"):
        fly_batch(ten_cases[:1], 0.03)


@pytest.mark.slow
def test_the_mujoco_batch_flies_the_mujoco_plant(derived, ten_cases):
    """Ten cases through mujoco.rollout with the native callback: the times of single MuJoCo
    flights, final states to 1e-9 (the same physics, stepped by rollout instead of mj_step)."""
    batch = fly_batch(ten_cases, 30.0, plant="mujoco")
    for index, case in enumerate(CASES):
        single = fly(MujocoPlant(), derived, ten_cases[index], 30.0)
        assert batch.outcome[index] == "hover", case
        assert batch.time_to_hover[index] == time_to_hover(single), case
        np.testing.assert_allclose(batch.final[index], single.state[-1], rtol=0, atol=1e-9)


def test_the_mujoco_batch_reports_a_failing_flight(ten_cases):
    starts = ten_cases[[9, 9]].copy()
    starts[1, 5] = 1e4
    batch = fly_batch(starts, 2.0, plant="mujoco", record=[0])
    assert batch.outcome[0] == "hover" and batch.outcome[1] in ("rotor", "diverged")
    assert np.isfinite(batch.time_to_hover[0]) and batch.failed_at[1] == 0.0
    recorded = batch.trajectories[0]  # flown again on the batch's plant
    assert recorded.plant == "mujoco" and time_to_hover(recorded) == batch.time_to_hover[0]
    np.testing.assert_allclose(recorded.state[-1], batch.final[0], rtol=0, atol=1e-9)


@pytest.mark.agreement
def test_reference_and_mujoco_plants_agree_through_the_batches():
    """The plants' agreement holds on the batch paths too: 20 random starts near hover flown 1 s
    closed loop by both batches end within 1e-11 of each other in velocity and rates."""
    rng = np.random.default_rng(2)
    starts = np.tile(trim().state, (20, 1))
    starts[:, 3:6] += rng.normal(0.0, 0.5, (20, 3))
    starts[:, 6:9] += rng.normal(0.0, 0.05, (20, 3))
    starts[:, 9:12] += rng.normal(0.0, 0.1, (20, 3))
    reference = fly_batch(starts, 1.0)
    mujoco_batch = fly_batch(starts, 1.0, plant="mujoco")
    difference = np.abs(reference.final - mujoco_batch.final)
    assert difference[:, 3:6].max() < 1e-11 and difference[:, 9:12].max() < 1e-11, difference.max(axis=0)


@pytest.mark.slow
def test_the_first_run_says_it_compiles_and_the_cache_is_where_the_user_wants_it(tmp_path):
    """With an empty cache, `mjheli fly` says it compiles the kernels (once) into the given
    folder, not into site-packages; the next run finds them and says nothing."""
    cache = tmp_path / "cache"
    environment = {**os.environ, "MJHELI_CACHE_DIR": str(cache)}
    environment.pop("NUMBA_CACHE_DIR", None)
    command = [sys.executable, "-m", "mjheli.cli", "fly", "--headless", "--duration", "0.02"]
    first = subprocess.run(command, capture_output=True, text=True, env=environment, cwd=tmp_path, timeout=600)
    assert first.returncode == 0, first.stderr
    assert "compiling the physics kernels, once" in first.stderr and str(cache) in first.stderr
    assert any(cache.rglob("*.nbi"))
    second = subprocess.run(command, capture_output=True, text=True, env=environment, cwd=tmp_path, timeout=600)
    assert second.returncode == 0 and "compiling" not in second.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]


def test_the_mujoco_batch_without_the_native_callback_flies_plant_by_plant(monkeypatch, ten_cases):
    """Where the native callback is off, the MuJoCo batch flies the flights one by one on MuJoCo
    plants (Python callback) and gives the same outcomes as the native batch."""
    starts = ten_cases[[9, 9]].copy()
    starts[1, 5] = 1e4
    native_batch = fly_batch(starts, 2.0, plant="mujoco")
    monkeypatch.setattr(mjheli.plants.mujoco, "_native_installed", lambda: False)
    plain = fly_batch(starts, 2.0, plant="mujoco")
    assert plain.outcome[0] == native_batch.outcome[0] == "hover"
    assert plain.outcome[1] == "diverged" and plain.failed_at[1] == 0.0
    assert plain.time_to_hover[0] == native_batch.time_to_hover[0]
    np.testing.assert_allclose(plain.final[0], native_batch.final[0], rtol=0, atol=1e-12)


def test_a_kernel_cache_that_cannot_be_written_is_said_once_before_the_flight(tmp_path):
    """numba caches nothing, silently, where it cannot write: the command says so instead of
    claiming that the kernels compile once."""
    from mjheli.physics.compiled import compile_notice

    blocked = tmp_path / "a-file"
    blocked.write_text("")
    notice = compile_notice(blocked / "cache")
    assert "cannot be written" in notice and "MJHELI_CACHE_DIR" in notice and "\n" not in notice
    fresh = compile_notice(tmp_path / "cache")
    assert fresh.startswith("mjheli: compiling the physics kernels, once") and "cannot" not in fresh
    (tmp_path / "cache" / "kernel.nbi").write_text("")
    assert compile_notice(tmp_path / "cache") is None
