"""Sign conventions, paper frame vs MuJoCo frame, in one place (mcdpr_sim/frames.py).

Each test checks a convention against MuJoCo itself, not against frames.py alone.
"""

import mujoco
import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.analytic import geometry
from mcdpr_sim.mjcf import frames
from mcdpr_sim.robot import ROBOTS_DIR, load_robot

EXACT = 1e-12   # pure float arithmetic on O(1) numbers: a few ulps


@pytest.fixture(scope="module")
def asym():
    robot = load_robot(ROBOTS_DIR / "asymmetric.toml")   # nothing symmetric to hide a sign
    model = mjcf.build_model(robot)
    data = mjcf.make_data(model)
    return robot, model, data, mjcf.model_index(model, robot)


def test_point_round_trip_and_gravity():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5, 2))
    mj = frames.point_to_mj(p)
    assert np.all(mj[:, 1] == 0.0) and np.allclose(mj[:, 2], p[:, 1])    # paper y is MuJoCo z
    assert np.array_equal(frames.point_from_mj(mj), p)
    assert np.array_equal(frames.gravity_to_mj(9.81), [0.0, 0.0, -9.81])


@pytest.mark.parametrize("phi", [0.3, -1.1, 2.5])
def test_ccw_angle_is_rotation_of_minus_phi_about_y(phi):
    q = frames.quat_from_angle(phi)
    v = np.zeros(3)
    mujoco.mju_rotVecQuat(v, np.array([1.0, 0.0, 0.0]), q)
    # Paper CCW: the body x axis goes to (cos phi, sin phi) in (x, y) = (x, z).
    assert np.allclose(v, [np.cos(phi), 0.0, np.sin(phi)], atol=EXACT)
    q_ref = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q_ref, np.array([0.0, 1.0, 0.0]), -phi)
    assert np.allclose(q, q_ref, atol=EXACT)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    assert frames.angle_from_xmat(R) == pytest.approx(phi, abs=EXACT)


def test_hinge_qpos_is_paper_angle_and_slides_are_world_coordinates(asym):
    robot, model, data, idx = asym
    rho = robot.default_rho()
    pose = np.array([1.0, 1.2, 0.4])
    mjcf.set_configuration(model, data, idx, rho, pose)
    assert np.allclose(frames.point_from_mj(data.xpos[idx.platform_body]), pose[:2], atol=EXACT)
    assert frames.angle_from_xmat(data.xmat[idx.platform_body]) == pytest.approx(pose[2], abs=EXACT)
    geo = geometry.cable_geometry(robot, rho, pose)
    assert np.allclose(frames.point_from_mj(data.site_xpos[idx.attach_site]), geo.attachments, atol=EXACT)
    assert np.allclose(frames.point_from_mj(data.site_xpos[idx.exit_site]), geo.exits, atol=EXACT)
    # A positive (CCW) base tilt raises the right foot: the base rocks onto its left foot.
    data.qpos[idx.base_qpos[0, 2]] = 0.05
    mujoco.mj_forward(model, data)
    feet = data.geom_xpos[idx.foot_geom]
    assert feet[idx.foot_right[0], 2] > feet[idx.foot_left[0], 2]
    assert mjcf.base_tilt(data, idx)[0] == 0.05


def test_wrench_conversion_matches_mujoco_generalised_forces(asym):
    robot, model, data, idx = asym
    mjcf.set_configuration(model, data, idx, robot.default_rho(), np.array([1.0, 1.2, 0.2]))
    w = np.array([3.0, -2.0, 0.7])                      # paper (f_x, f_y, m_z)
    force, torque = frames.wrench_to_mj(w)
    assert np.allclose(frames.wrench_from_mj(force, torque), w, atol=EXACT)
    qfrc = np.zeros(model.nv)
    mujoco.mj_applyFT(model, data, force, torque, data.xpos[idx.platform_body], idx.platform_body, qfrc)
    assert np.allclose(qfrc[idx.platform_dof], w, atol=EXACT)


def test_tension_sign_ctrl_is_pull(asym):
    """ctrl = tension >= 0; the cable pulls the platform towards its exit: qfrc = W[:, i] tau."""
    robot, model, data, idx = asym
    rho, pose = robot.default_rho(), np.array([1.0, 1.2, 0.2])
    W = geometry.wrench_matrix(robot, rho, pose)
    lo, hi = model.actuator_ctrlrange[idx.tension_actuator].T
    assert np.all(lo == 0.0) and np.allclose(hi, robot.arrays.tau_max)
    assert np.all(model.actuator_gear[idx.tension_actuator, 0] == frames.TENSION_GEAR)
    for i in range(robot.n_cables):
        mjcf.set_configuration(model, data, idx, rho, pose)
        data.ctrl[:] = 0.0
        data.ctrl[idx.tension_actuator[i]] = frames.tension_to_ctrl(7.5)
        mujoco.mj_forward(model, data)
        assert mjcf.cable_tensions(data, idx)[i] == pytest.approx(7.5, abs=EXACT)
        assert np.allclose(data.qfrc_actuator[idx.platform_dof], 7.5 * W[:, i], atol=1e-9)
        # Tendon force is negative (pulling): it shortens the tendon.
        assert data.ten_length[idx.tendon[i]] > 0 and 7.5 * frames.TENSION_GEAR < 0
    # The simulator's W from the tendon Jacobian uses the same sign.
    assert np.allclose(mjcf.wrench_matrix(model, data, idx), W, atol=1e-9)


def test_gravity_pulls_platform_down_paper_y(asym):
    robot, model, data, idx = asym
    mjcf.set_configuration(model, data, idx, robot.default_rho(), np.array([1.0, 1.2, 0.0]))
    data.ctrl[:] = 0.0
    data.ctrl[idx.drive_actuator[idx.drive_actuator >= 0]] = robot.default_rho()[idx.drive_actuator >= 0]
    mujoco.mj_forward(model, data)
    assert data.qacc[idx.platform_dof] == pytest.approx([0.0, -robot.gravity, 0.0], abs=1e-9)
