"""Model facts of assets/coman.xml and the robot module (COMAN_MODEL.md §2–§7)."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from coman_run_env import layout as L
from coman_run_env.body import robot as R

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
    assert set(names) == (set(R.ROOT_JOINTS) | set(R.MJCF_JOINTS.values()) | {R.WAIST_JOINT, *R.TOE_JOINTS}
                          | set(R.HELD_JOINTS))
    assert model.neq == 0 and model.nu == 0


def test_weld_waist_removes_waistsag(model: mujoco.MjModel) -> None:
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
    assert data.xpos[model.body("Waist").id][2] == pytest.approx(0.5268)


def test_home_com_height(model: mujoco.MjModel) -> None:
    data = _home(model)
    assert data.subtree_com[model.body("Waist").id][2] == pytest.approx(R.HOME.com_height, abs=5e-4)


def test_com_matches_pack_exactly_at_home_with_held_joints_at_zero(model: mujoco.MjModel) -> None:
    """The pack's home COM (−0.001632, −0.000129, 0.538379) was computed with shoulder roll/yaw at 0, which is the
    home pose now that they are SEA-held hinges (their ±0.09/±0.14 rad references are reached by the loop)."""
    data = _home(model)
    com = data.subtree_com[model.body("Waist").id]
    pack = json.loads(PACK_JSON.read_text())["com_world_at_home_m"] if PACK_JSON.exists() else [-0.001632, -0.000129,
                                                                                                 0.538379]
    np.testing.assert_allclose(com, pack, atol=2e-6)


@pytest.mark.parametrize("body,mass,iyy", [
    ("RHipmot", 3.617306, 0.0265146), ("RLowLeg", 2.139739, 0.0107087), ("RFoot", 0.7346, 0.00069943),
    ("RFoot_distal", 0.2449, 3.316e-05), ("LHipmot", 3.617306, 0.0265146), ("LElb", 0.633069, 0.00027781),
])
def test_fused_segments_match_lumped_table(model: mujoco.MjModel, body: str, mass: float, iyy: float) -> None:
    """COMAN_MODEL.md §3 lumped planar segments: welded children fused into their jointed parent."""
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
    for name in [*R.MJCF_JOINTS.values(), R.WAIST_JOINT, *R.TOE_JOINTS, "root_pitch"]:
        j = model.joint(name).id
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_allclose(model.jnt_axis[j], [0.0, 1.0, 0.0], atol=0)
        np.testing.assert_allclose(data.xaxis[j], [0.0, 1.0, 0.0], atol=1e-12)
    for name, roll, yaw in (("R", -0.09, -0.14), ("L", 0.09, 0.14)):
        data.qpos[model.joint(name + "ShLat").qposadr[0]] = roll
        data.qpos[model.joint(name + "ShYaw").qposadr[0]] = yaw
    mujoco.mj_forward(model, data)
    for name, roll, yaw in (("RElb", -0.09, -0.14), ("LElb", 0.09, 0.14)):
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
    base = _site_after(model, "RHipSag", 0.0, "sole_r")
    assert _site_after(model, "RHipSag", 0.2, "sole_r")[0] < base[0] - 0.05
    assert _site_after(model, "LKneeSag", 0.3, "sole_l")[0] < base[0] - 0.02
    assert _site_after(model, "RAnkSag", 0.2, "toe_r")[2] < -0.005
    data = _home(model)
    data.qpos[model.joint("RToe").qposadr[0]] = 0.3
    mujoco.mj_forward(model, data)
    tip = data.site_xpos[model.site("toe_r").id] + data.site_xmat[model.site("toe_r").id].reshape(3, 3) @ [0.035, 0, 0]
    assert tip[2] < -0.005
    data = _home(model)
    data.qpos[model.joint("root_pitch").qposadr[0]] = 0.2
    mujoco.mj_forward(model, data)
    assert data.xipos[model.body("DWS").id][0] > 0.03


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
    assert m.geom_contype[m.geom("sole_r_col").id] == 1 and m.geom_conaffinity[m.geom("floor").id] == 1


def test_index_maps_follow_layout_joint_order(model: mujoco.MjModel) -> None:
    idx = R.RobotIndex.from_model(model)
    for k, name in enumerate(L.JOINT_NAMES):
        assert model.joint(R.MJCF_JOINTS[name]).qposadr[0] == idx.joints[k]
    assert (idx.x, idx.z, idx.pitch) == tuple(model.joint(n).qposadr[0] for n in R.ROOT_JOINTS)
    assert idx.toe_r == model.joint("RToe").qposadr[0] and idx.waist == model.joint("WaistSag").qposadr[0]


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
    """OPTIMIZED_PARAMS.md §5 [DERIVED]: both feet airborne, the right heel about 4.5 cm above the ground."""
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
