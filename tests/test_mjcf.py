"""models/r50.xml and models/scene.xml: the numbers of r50.toml, Menagerie's layout, a clean
1 s run, the hover keyframe, and that the installed package finds them."""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import mjheli
from mjheli import R50, trim
from mjheli.physics.params import MODEL_DIR
from mjheli.physics.state import INPUT_NAMES, N_ROTOR_STATES, ROTOR_STATES, STATE_NAMES
from mjheli.plants.mujoco import MujocoPlant

AIRCRAFT = MODEL_DIR / "r50.xml"
SCENE = MODEL_DIR / "scene.xml"
ROOT = Path(__file__).parents[1]


def test_models_ship_inside_the_package():
    assert Path(mjheli.__file__).parent / "models" == MODEL_DIR
    assert AIRCRAFT.is_file() and SCENE.is_file()
    link = ROOT / "mjheli" / "models"
    assert link.is_symlink() and link.resolve() == (ROOT / "models").resolve()
    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "models/*.xml" in package_data["mjheli"]


def test_mass_and_inertia_are_r50_toml():
    model = mujoco.MjModel.from_xml_path(str(AIRCRAFT))
    body = model.body("r50")
    assert body.mass[0] == R50.m
    assert body.inertia.tolist() == [R50.I_xx, R50.I_yy, R50.I_zz]
    assert body.ipos.tolist() == [0.0, 0.0, 0.0]  # body origin at the COG
    assert body.iquat.tolist() == [1.0, 0.0, 0.0, 0.0]  # principal axes are the body axes


def test_pilot_input_ranges_are_r50_toml_limits():
    """The MJCF's ctrlrange of the four pilot inputs is the parameter file's Table 9.1, and a plant
    built from other limits carries those."""
    model = mujoco.MjModel.from_xml_path(str(AIRCRAFT))
    for name, limits in zip(INPUT_NAMES, R50.input_limits):
        assert model.actuator(name).ctrlrange.tolist() == limits.tolist(), name
        assert model.actuator(name).ctrllimited[0] == 1, name
    wider = R50.replace(u_ped_min=-80.0, u_ped_max=80.0, u_col_max=0.2)
    plant = MujocoPlant(wider)
    assert plant.model.actuator("u_ped").ctrlrange.tolist() == [-80.0, 80.0]
    assert plant.model.actuator("u_col").ctrlrange.tolist() == [0.0, 0.2]


def test_rotor_hubs_sit_where_the_parameters_put_them():
    model = mujoco.MjModel.from_xml_path(str(AIRCRAFT))
    # FLU body frame: the hub h_m above the COG, the tail rotor l_t behind and h_t above
    np.testing.assert_array_equal(model.site("main_rotor_hub").pos, [R50.l_m, -R50.y_m, R50.h_m])
    np.testing.assert_array_equal(model.site("tail_rotor_hub").pos, [-R50.l_t, 0.0, R50.h_t])
    np.testing.assert_array_equal(model.site("imu").pos, [0.0, 0.0, 0.0])
    assert model.geom("main_rotor").size[0] == R50.R
    assert model.geom("tail_rotor").size[0] == R50.R_t


def test_menagerie_layout():
    text = AIRCRAFT.read_text()
    root = ET.fromstring(text)
    order = ["compiler", "option", "default", "asset", "worldbody", "actuator", "sensor", "keyframe"]
    assert [child.tag for child in root] == order
    indents = {len(line) - len(line.lstrip(" ")) for line in text.splitlines() if line.strip()}
    assert all(indent % 2 == 0 for indent in indents)
    assert all(geom.mass == 0 for geom in mujoco.MjSpec.from_file(str(AIRCRAFT)).geoms)  # <inertial> alone
    model = mujoco.MjModel.from_xml_path(str(AIRCRAFT))
    visual = root.find("default/default/default[@class='visual']/geom").attrib
    assert visual == {"group": "2", "contype": "0", "conaffinity": "0", "mass": "0"}
    assert root.find("default/default/default[@class='collision']") is not None
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    assert model.opt.gravity.tolist() == [0.0, 0.0, -R50.g]


def test_scene_steps_one_second_without_warnings():
    model = mujoco.MjModel.from_xml_path(str(SCENE))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    mujoco.mj_step(model, data, round(1.0 / model.opt.timestep))
    assert data.time == pytest.approx(1.0)
    assert data.warning.number.tolist() == [0] * len(data.warning.number)
    assert np.isfinite(data.qpos).all()


def test_hover_keyframe_holds_the_trim():
    hover = trim()
    plant = MujocoPlant()
    key = plant.model.key("hover")
    mujoco.mj_resetDataKeyframe(plant.model, plant.data, key.id)
    np.testing.assert_allclose(plant.state[3:], hover.state[3:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(key.ctrl[:4], hover.inputs, rtol=0, atol=1e-15)
    plant.forward(key.ctrl[:4])
    assert np.abs(plant.data.qacc).max() < 1e-9
    assert np.abs(plant.data.act_dot).max() < 1e-9


def test_rotor_states_are_the_integrator_activations_after_the_pilot_inputs():
    """ctrl = the four pilot inputs, then the derivatives of the rotor states; act = those states,
    named and ordered as mjheli.physics.state.ROTOR_STATES."""
    model = MujocoPlant().model
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == [*INPUT_NAMES, *STATE_NAMES[ROTOR_STATES]]
    assert model.na == N_ROTOR_STATES == len(STATE_NAMES[ROTOR_STATES])
    dyntypes = [int(model.actuator_dyntype[i]) for i in range(model.nu)]
    assert dyntypes == [int(mujoco.mjtDyn.mjDYN_NONE)] * 4 + [int(mujoco.mjtDyn.mjDYN_INTEGRATOR)] * N_ROTOR_STATES
