"""Model facts of assets/coman.xml and assets/scene.xml and the robot module (docs/model.md#bodies-and-masses–§7)."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from coman_run_env import assets_dir
from coman_run_env import layout as L
from coman_run_env.body import physics as P
from coman_run_env.body import robot as R

sys.path.insert(0, str(Path(__file__).parent))
from model_arrays import MODEL_ARRAYS_FILE, VARIANTS, model_arrays  # noqa: E402

PACK_JSON = Path("/work/shared/reference/coman_model.json")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return R.load_model()


def _home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def test_total_mass_is_sum_of_the_26_bodies(model: mujoco.MjModel) -> None:
    assert model.body_subtreemass[0] == pytest.approx(R.HOME.total_mass, abs=1e-6)


def test_twentyone_dofs_root_torque_waist_toes_held(model: mujoco.MjModel) -> None:
    names = [model.joint(i).name for i in range(model.njnt)]
    assert model.nq == model.nv == 21
    assert set(names) == (set(R.ROOT_JOINTS) | set(L.JOINT_NAMES) | {R.WAIST_JOINT, *R.TOE_JOINTS}
                          | set(R.HELD_JOINTS))
    assert model.neq == 0 and model.nu == 0


def test_weld_waist_removes_the_waist_hinge(model: mujoco.MjModel) -> None:
    welded = R.load_model(weld_waist=True)
    assert welded.nq == 20
    assert mujoco.mj_name2id(welded, mujoco.mjtObj.mjOBJ_JOINT, R.WAIST_JOINT) == -1
    assert welded.body_subtreemass[0] == pytest.approx(model.body_subtreemass[0])
    assert R.RobotIndex.from_model(welded).waist == -1


def test_home_pose_soles_on_ground_and_waist_height(model: mujoco.MjModel) -> None:
    data = _home(model)
    assert data.qpos[R.RobotIndex.from_model(model).z] == pytest.approx(R.HOME.waist_height)
    for site in ("sole_r", "sole_l", "toe_r", "toe_l"):
        assert data.site(site).xpos[2] == pytest.approx(0.0, abs=1e-12)
    assert data.xpos[model.body("waist").id][2] == pytest.approx(0.5268)


def test_home_com_height(model: mujoco.MjModel) -> None:
    data = _home(model)
    assert data.subtree_com[model.body("waist").id][2] == pytest.approx(R.HOME.com_height, abs=5e-4)


def test_com_matches_pack_exactly_at_home_with_held_joints_at_zero(model: mujoco.MjModel) -> None:
    """The pack's home COM (−0.001632, −0.000129, 0.538379) was computed with shoulder roll/yaw at 0, which is the
    home pose now that they are SEA-held hinges (their ±0.09/±0.14 rad references are reached by the loop)."""
    data = _home(model)
    com = data.subtree_com[model.body("waist").id]
    pack = json.loads(PACK_JSON.read_text())["com_world_at_home_m"] if PACK_JSON.exists() else [-0.001632, -0.000129,
                                                                                                 0.538379]
    np.testing.assert_allclose(com, pack, atol=2e-6)


@pytest.mark.parametrize("body,mass,iyy", [
    ("thigh_r", 3.617306, 0.0265146), ("shank_r", 2.139739, 0.0107087), ("foot_r", 0.7346, 0.00069943),
    ("toe_r", 0.2449, 3.316e-05), ("thigh_l", 3.617306, 0.0265146), ("forearm_l", 0.633069, 0.00027781),
])
def test_fused_segments_match_lumped_table(model: mujoco.MjModel, body: str, mass: float, iyy: float) -> None:
    """docs/model.md#bodies-and-masses lumped planar segments: welded children fused into their jointed parent."""
    b = model.body(body).id
    assert model.body_mass[b] == pytest.approx(mass, rel=1e-6)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[b])
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
    assert inertia[1, 1] == pytest.approx(iyy, rel=1e-4)


def test_sagittal_hinges_turn_about_world_y(model: mujoco.MjModel) -> None:
    """All R2 joints turn about their local +y, which is world +y at home; the elbow axes are tilted by the shoulder
    roll/yaw hinges (position-held at ∓0.09/∓0.14 rad in the original) when those are at their references."""
    data = _home(model)
    for name in [*L.JOINT_NAMES, R.WAIST_JOINT, *R.TOE_JOINTS, "root_pitch"]:
        j = model.joint(name).id
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_allclose(model.jnt_axis[j], [0.0, 1.0, 0.0], atol=0)
        np.testing.assert_allclose(data.xaxis[j], [0.0, 1.0, 0.0], atol=1e-12)
    for side, roll, yaw in (("r", -0.09, -0.14), ("l", 0.09, 0.14)):
        data.qpos[model.joint("shoulder_roll_" + side).qposadr[0]] = roll
        data.qpos[model.joint("shoulder_yaw_" + side).qposadr[0]] = yaw
    mujoco.mj_forward(model, data)
    for name, roll, yaw in (("elbow_r", -0.09, -0.14), ("elbow_l", 0.09, 0.14)):
        rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        np.testing.assert_allclose(data.xaxis[model.joint(name).id], rx @ rz @ [0.0, 1.0, 0.0], atol=1e-12)


def _site_after(model: mujoco.MjModel, joint: str, angle: float, site: str) -> np.ndarray:
    data = _home(model)
    data.qpos[model.joint(joint).qposadr[0]] = angle
    mujoco.mj_forward(model, data)
    return data.site(site).xpos.copy()


def test_sign_conventions(model: mujoco.MjModel) -> None:
    """hip + = extension (foot backward), knee + = flexion (foot backward), ankle + = plantar-flexion (toes down),
    toe + = toe plate down, pitch + = forward lean."""
    base = _site_after(model, "hip_r", 0.0, "sole_r")
    assert _site_after(model, "hip_r", 0.2, "sole_r")[0] < base[0] - 0.05
    assert _site_after(model, "knee_l", 0.3, "sole_l")[0] < base[0] - 0.02
    assert _site_after(model, "ankle_r", 0.2, "toe_r")[2] < -0.005
    data = _home(model)
    data.qpos[model.joint("toe_r").qposadr[0]] = 0.3
    mujoco.mj_forward(model, data)
    tip = data.site_xpos[model.site("toe_r").id] + data.site_xmat[model.site("toe_r").id].reshape(3, 3) @ [0.035, 0, 0]
    assert tip[2] < -0.005
    data = _home(model)
    data.qpos[model.joint("root_pitch").qposadr[0]] = 0.2
    mujoco.mj_forward(model, data)
    assert data.xipos[model.body("torso_pitch").id][0] > 0.03


def test_toe_springs_and_no_other_passive_elements(model: mujoco.MjModel) -> None:
    for j in range(model.njnt):
        name = model.joint(j).name
        dof = model.jnt_dofadr[j]
        if name in R.TOE_JOINTS:
            assert model.jnt_stiffness[j] == 30.0 and model.dof_damping[dof] == 1.0
            assert model.qpos_spring[model.jnt_qposadr[j]] == 0.0
        else:
            assert model.jnt_stiffness[j] == 0.0 and model.dof_damping[dof] == 0.0
        assert not model.jnt_limited[j]


def test_collisions_and_constraints_disabled_for_paper_contact(model: mujoco.MjModel) -> None:
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    assert model.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    assert model.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    assert model.nmesh == 0


def test_mujoco_contact_variant_enables_foot_plates_and_touch_sensors() -> None:
    m = R.load_model(mujoco_contact=True)
    assert not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert m.nsensor == 4
    assert m.geom_contype[m.geom("sole_collision_r").id] == 1 and m.geom_conaffinity[m.geom("floor").id] == 1


def test_index_maps_follow_layout_joint_order(model: mujoco.MjModel) -> None:
    idx = R.RobotIndex.from_model(model)
    for k, name in enumerate(L.JOINT_NAMES):
        assert model.joint(name).qposadr[0] == idx.joints[k]
    assert (idx.x, idx.z, idx.pitch) == tuple(model.joint(n).qposadr[0] for n in R.ROOT_JOINTS)
    assert idx.toe_r == model.joint("toe_r").qposadr[0] and idx.waist == model.joint("waist").qposadr[0]


def test_missing_model_path_raises(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found"):
        R.load_model(tmp_path / "nope.xml")


def test_malformed_model_raises(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ValueError, match="malformed"):
        R.load_model(bad)
    wrong = tmp_path / "wrong.xml"
    wrong.write_text("<mujoco><worldbody><geom type='nosuchtype'/></worldbody></mujoco>")
    with pytest.raises(ValueError):
        R.load_model(wrong)


def test_initial_state_follows_table_one() -> None:
    idx = R.RobotIndex.from_model(R.load_model())
    q, dq = R.initial_qpos_qvel(idx)
    assert q[idx.z] == 0.51223863 and dq[idx.x] == 1.5 and q[idx.pitch] == 0.06613346
    assert q[idx.joints[L.J_SH_R]] == pytest.approx(-0.050456, abs=1e-6)
    assert q[idx.joints[L.J_SH_L]] == pytest.approx(-0.549544, abs=1e-6)
    assert dq[idx.joints[L.J_SH_R]] == 4.87004676 and dq[idx.joints[L.J_SH_L]] == -4.87004676
    assert q[idx.joints[L.J_ELB_R]] == q[idx.joints[L.J_ELB_L]] == -0.25
    assert q[idx.waist] == q[idx.toe_r] == q[idx.x] == 0.0
    q2, _ = R.initial_qpos_qvel(idx, {"q_hip_r": -0.5})
    assert q2[idx.joints[L.J_HIP_R]] == -0.5
    assert q2[idx.joints[L.J_SH_R]] == pytest.approx(0.3 * (0.06109374 + 0.5) - 0.3)
    with pytest.raises(ValueError):
        R.initial_qpos_qvel(idx, {"bogus": 1.0})
    with pytest.raises(ValueError):
        R.initial_qpos_qvel(idx, {"z_w": float("nan")})


def test_initial_state_is_in_flight_right_leg_landing_first() -> None:
    """docs/parameter_sets.md#initial-state [DERIVED]: both feet airborne, the right heel about 4.5 cm above the
    ground."""
    m = R.load_model()
    idx = R.RobotIndex.from_model(m)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = R.initial_qpos_qvel(idx)
    mujoco.mj_forward(m, d)
    pi, pc = R.robot_pi(idx), R.robot_pc()
    kin = np.zeros(R.K_N)
    lowest = []
    for side in range(2):
        R.leg_kinematics(d.qpos, d.qvel, pi, pc, side, kin)
        lowest.append(min(kin[R.K_ROWS + 4 * i + 1] for i in range(7)))
    assert 0.03 < lowest[0] < 0.06
    assert lowest[1] > 0.1


# ------------------------------------------------------------------------------------------------- the model files
def test_model_compiles_to_the_recorded_dynamics_arrays_bit_for_bit() -> None:
    """Masses, inertias, frames, joint axes, springs, geoms and sites (tests/model_arrays.py), per variant."""
    with np.load(MODEL_ARRAYS_FILE) as f:
        recorded = {k: f[k] for k in f.files}
    for variant, kwargs in VARIANTS.items():
        arrays = model_arrays(R.load_model(**kwargs))
        for field, arr in arrays.items():
            rec = recorded[f"{variant}/{field}"]
            assert arr.shape == rec.shape, (variant, field)
            assert np.ascontiguousarray(arr, dtype=rec.dtype).tobytes() == rec.tobytes(), (variant, field)


PACK_STOP_RANGES_DEG = {
    "hip_r": (-120.0, 70.0), "knee_r": (-15.0, 120.0), "ankle_r": (-90.0, 90.0),
    "hip_l": (-120.0, 70.0), "knee_l": (-15.0, 120.0), "ankle_l": (-90.0, 90.0),
    "shoulder_r": (-90.0, 90.0), "elbow_r": (-120.0, 45.0), "shoulder_l": (-90.0, 90.0), "elbow_l": (-120.0, 45.0),
    "waist": (-60.0, 90.0), "toe_r": (-45.0, 45.0), "toe_l": (-45.0, 45.0),
}
"""docs/model.md#actuators table and §6 (toes ±45°) [deg], in STOP_JOINTS order."""


def test_stop_ranges_are_read_from_the_model_and_equal_the_pack_table(model: mujoco.MjModel) -> None:
    ranges = R.stop_ranges(model)
    assert tuple(ranges) == R.STOP_JOINTS == tuple(PACK_STOP_RANGES_DEG)
    pc = R.robot_pc(model)
    for i, (name, (lo, hi)) in enumerate(PACK_STOP_RANGES_DEG.items()):
        assert ranges[name] == (math.radians(lo), math.radians(hi)), name       # exact: the kernel's thresholds
        assert (pc[R.PC_LIM_LO + i], pc[R.PC_LIM_HI + i]) == ranges[name]
        assert not model.jnt_limited[model.joint(name).id]                       # a termination, not a limit
    np.testing.assert_array_equal(R.robot_pc(), pc)


def test_stop_range_of_a_welded_joint_is_unbounded_and_a_missing_one_raises(tmp_path: Path) -> None:
    assert R.stop_ranges(R.load_model(weld_waist=True))["waist"] == (-math.inf, math.inf)
    bare = tmp_path / "bare.xml"
    bare.write_text("<mujoco><worldbody><body><joint name='hip_r' axis='0 1 0'/><geom size='0.1'/></body>"
                    "</worldbody></mujoco>")
    with pytest.raises(ValueError, match="hip_r.*no stop range"):
        R.stop_ranges(mujoco.MjModel.from_xml_path(str(bare)))


def test_physics_reads_its_stop_ranges_from_the_model_it_loaded(tmp_path: Path) -> None:
    """A model whose knee stop range is edited moves the kernel's threshold with it."""
    (tmp_path / "coman.xml").write_text((assets_dir() / "coman.xml").read_text().replace(
        'range="-0.2617993877991494 2.0943951023931953"', 'range="-0.5 2.0943951023931953"'))
    (tmp_path / "scene.xml").write_text((assets_dir() / "scene.xml").read_text())
    phys = P.Physics(model_path=str(tmp_path / "scene.xml"))
    assert phys.pc[R.PC_LIM_LO + L.J_KNEE_R] == -0.5
    assert P.Physics().pc[R.PC_LIM_LO + L.J_KNEE_R] == math.radians(-15.0)


def test_scene_has_the_floor_a_light_a_skybox_and_the_tracking_camera(model: mujoco.MjModel) -> None:
    floor = model.geom("floor")
    assert floor.type == mujoco.mjtGeom.mjGEOM_PLANE and floor.bodyid == 0 and np.all(floor.pos == 0)
    assert model.nlight >= 1 and model.light("sun").type == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    assert mujoco.mjtTexture.mjTEXTURE_SKYBOX in model.tex_type
    cam = model.camera("track")
    assert cam.mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM and cam.bodyid == model.body("waist").id


def test_robot_file_alone_is_the_same_robot_without_the_scene(model: mujoco.MjModel) -> None:
    robot = R.load_model(assets_dir() / "coman.xml")
    assert mujoco.mj_name2id(robot, mujoco.mjtObj.mjOBJ_GEOM, "floor") == -1 and robot.nlight == 0
    assert (robot.nbody, robot.njnt, robot.nq) == (model.nbody, model.njnt, model.nq)
    np.testing.assert_array_equal(robot.body_mass, model.body_mass)
    assert robot.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM


def test_option_matches_the_paper_profile_step(model: mujoco.MjModel) -> None:
    """The file's step is the default (paper) profile's; RK4 is MuJoCo's integrator closest to its own."""
    assert model.opt.timestep == P.PROFILES["paper"]["timestep"]
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


NAME = re.compile(r"^[a-z][a-z0-9]*(_[a-z0-9]+)*$")
"""The naming scheme: lower snake_case words; a sided element ends in _r or _l."""
NAMED = {mujoco.mjtObj.mjOBJ_BODY: "nbody", mujoco.mjtObj.mjOBJ_JOINT: "njnt", mujoco.mjtObj.mjOBJ_GEOM: "ngeom",
         mujoco.mjtObj.mjOBJ_SITE: "nsite", mujoco.mjtObj.mjOBJ_CAMERA: "ncam", mujoco.mjtObj.mjOBJ_LIGHT: "nlight",
         mujoco.mjtObj.mjOBJ_SENSOR: "nsensor", mujoco.mjtObj.mjOBJ_ACTUATOR: "nu",
         mujoco.mjtObj.mjOBJ_MATERIAL: "nmat", mujoco.mjtObj.mjOBJ_TEXTURE: "ntex", mujoco.mjtObj.mjOBJ_KEY: "nkey"}
"""The named MuJoCo object types and their counts in MjModel."""


@pytest.mark.parametrize("kwargs", [{}, {"mujoco_contact": True}])
def test_every_name_follows_the_scheme_and_sides_mirror(kwargs: dict) -> None:
    m = R.load_model(**kwargs)
    for obj, count in NAMED.items():
        names = [mujoco.mj_id2name(m, obj, i) for i in range(getattr(m, count))]
        names = [n for n in names if n]                      # the world body and unnamed visual geoms
        bad = [n for n in names if not NAME.match(n)]
        assert not bad, (obj, bad)
        right = {n[:-2] for n in names if n.endswith("_r")}
        left = {n[:-2] for n in names if n.endswith("_l")}
        assert right == left, (obj, right ^ left)
    joints = {m.joint(i).name for i in range(m.njnt)}
    assert set(L.JOINT_NAMES) <= joints and set(R.STOP_JOINTS) <= joints
