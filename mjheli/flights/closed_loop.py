"""Compiled closed loops: whole flights of the reference model, one or a batch, without Python.

`fly_reference` is the loop of `mjheli.flights.flight.fly` (measure, command, saturate, hold for 20 ms
of RK4 steps) written as a kernel over the same kernels the Python path runs: `rk4_steps` of
the reference model and `update_into` of the controller. `fly_batch` runs many such flights
on all cores (`numba.prange`), each with its own start, parameter vector and (optionally)
controller design, and summarises each flight as it goes so that a batch of thousands needs no
per-sample storage.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from mjheli.control.controller import NO_REFERENCE, update_into
from mjheli.control.design import DesignArrays
from mjheli.physics.compiled import OK, inline_kernel, kernel, parallel_kernel
from mjheli.physics.frames import wrapped_angle
from mjheli.physics.state import MEASUREMENT_NAMES, N_STATES, STATE_NAMES, WIND_SIZE
from mjheli.plants.reference import rk4_steps

# The measured outputs (MEASUREMENT_NAMES: u, v, w, p, q, r, psi) as indices into the state.
MEASURED = np.array([STATE_NAMES.index(name) for name in MEASUREMENT_NAMES], dtype=np.int64)
# Columns of a batch's outcome table: status, failing row, time to hover, then where the largest
# |state|, the saturation shares of the four inputs and the final state start.
LARGEST, SATURATION, FINAL, OUTCOME_WIDTH = 3, 3 + N_STATES, 7 + N_STATES, 7 + 2 * N_STATES
STILL_AIR = np.zeros(WIND_SIZE)  # the compiled flights fly in still air (read-only in the kernels)
HOVER_ANGLE = 0.1  # rad, every |Euler angle| below this ... (Table 11.5)
HOVER_SPEED = 0.5  # m/s, ... and every |body velocity| below this: "in hover"


@kernel
def fly_reference(pv, rotor, design, state, n_rows, n_steps, h, max_turn, states, commanded, applied, estimates):
    """Fly `state` (N_STATES, advanced in place) closed loop for n_rows samples of n_steps RK4 steps.

    Writes each sample's state, command, applied input and estimate (absolute) into the row
    arrays. Returns (status, row, steps done in that row, the failing state): OK and n_rows
    when the flight completed, else the status of `rk4_steps` at that row.
    """
    n = design.Phi.shape[0]
    x_hat, x_i = np.zeros(n), np.zeros(design.L_i.shape[1])
    failed = np.empty(N_STATES)
    measurement = np.empty(7)
    for row in range(n_rows):
        states[row] = state
        for k in range(7):
            measurement[k] = state[MEASURED[k]]
        update_into(design, x_hat, x_i, row > 0, measurement, NO_REFERENCE, commanded[row], applied[row])
        estimates[row] = x_hat + design.estimate_offset
        if row < n_rows - 1:
            status, done = rk4_steps(pv, rotor, state, applied[row], STILL_AIR, math.inf, h, n_steps, max_turn, failed)
            if status != OK:
                return status, row, done, failed
    return OK, n_rows, 0, failed


@inline_kernel
def _in_hover(state):
    for i in range(6, 9):
        if abs(wrapped_angle(state[i])) >= HOVER_ANGLE:
            return False
    return abs(state[3]) < HOVER_SPEED and abs(state[4]) < HOVER_SPEED and abs(state[5]) < HOVER_SPEED


@inline_kernel
def note_sample(state, k, largest, entered):
    """Book-keeping of one sample of a summarised flight: the largest |state| so far, and the
    sample at which the current stretch in the hover box began (-1: outside it). Returns `entered`."""
    for i in range(N_STATES):
        largest[i] = max(largest[i], abs(state[i]))
    if not _in_hover(state):
        return -1
    return k if entered < 0 else entered


@inline_kernel
def note_saturation(commanded, applied, saturated):
    for i in range(4):
        if applied[i] != commanded[i]:
            saturated[i] += 1.0


@kernel
def fly_summary(pv, rotor, design, start, n_rows, n_steps, h, max_turn, dt, largest, saturated, final):
    """One flight like `fly_reference`, summarised: returns (status, row, time to hover or -1).

    `largest` (N_STATES) gets the largest |state| reached, `saturated` (4) the share of samples in
    which each input was clipped, `final` (N_STATES) the last good state. The time to hover is the
    report's metric: the start of the last stretch in the hover box, if the flight ends in it.
    """
    n = design.Phi.shape[0]
    x_hat, x_i = np.zeros(n), np.zeros(design.L_i.shape[1])
    failed, measurement = np.empty(N_STATES), np.empty(7)
    commanded, applied = np.empty(4), np.empty(4)
    state = start.copy()
    largest[:] = 0.0
    saturated[:] = 0.0
    entered = -1
    status, row = OK, n_rows
    for k in range(n_rows):
        entered = note_sample(state, k, largest, entered)
        for i in range(7):
            measurement[i] = state[MEASURED[i]]
        update_into(design, x_hat, x_i, k > 0, measurement, NO_REFERENCE, commanded, applied)
        note_saturation(commanded, applied, saturated)
        if k < n_rows - 1:
            status, _ = rk4_steps(pv, rotor, state, applied, STILL_AIR, math.inf, h, n_steps, max_turn, failed)
            if status != OK:
                row = k
                break
    final[:] = state
    samples = n_rows if status == OK else row + 1
    for i in range(4):
        saturated[i] /= samples
    hover_time = entered * dt if status == OK and entered >= 0 else -1.0
    return status, row, hover_time


def stack_designs(designs) -> tuple[np.ndarray, ...]:
    """Designs of one state set as a tuple of arrays, each `DesignArrays` field stacked along a
    first axis (what parallel kernels can take; `pick_design` gets one back)."""
    return tuple(np.stack([np.asarray(getattr(d.arrays, field)) for d in designs]) for field in DesignArrays._fields)


@inline_kernel
def pick_design(stacked, d):
    """Design number d of `stack_designs`."""
    return DesignArrays(
        stacked[0][d], stacked[1][d], stacked[2][d], stacked[3][d], stacked[4][d], stacked[5][d], stacked[6][d],
        stacked[7][d], stacked[8][d], stacked[9][d], stacked[10][d], stacked[11][d], stacked[12][d], stacked[13][d],
        stacked[14][d], stacked[15][d], stacked[16][d], stacked[17][d], stacked[18][d], stacked[19][d], stacked[20][d],
        stacked[21][d], stacked[22][d],
    )


@parallel_kernel
def fly_batch_kernel(pvs, rotor, designs, design_of, starts, n_rows, n_steps, h, max_turn, dt, outcome):
    """`fly_summary` for every flight i (start starts[i], parameters pvs[i], design number
    design_of[i] of the stacked `designs`).

    `outcome` (N, OUTCOME_WIDTH): status, failing row, time to hover (-1: none), largest |state|,
    saturation shares, final state. One flight's failure never stops the others.
    """
    for i in prange(starts.shape[0]):
        row = outcome[i]
        status, failed_row, hover_time = fly_summary(
            pvs[i], rotor, pick_design(designs, design_of[i]), starts[i], n_rows, n_steps, h, max_turn, dt,
            row[LARGEST:SATURATION], row[SATURATION:FINAL], row[FINAL:OUTCOME_WIDTH],
        )
        row[0], row[1], row[2] = status, failed_row, hover_time
