"""Friction-held bases in the MuJoCo model (issue 13): the model's structure, the friction cone's
slip onset against the Coulomb limit mu_f N, creep below it, and the rigid option.

The pull is a force on the base's slide joint (``qfrc_applied``): it acts along x at ground level
through the hinge, like a horizontal ground load, so the summed normal force stays m g and the
Coulomb limit is exactly mu_f m g. The platform floats (gravity compensation): nothing else
loads the base. Every pull starts after SETTLE_T at rest: the model starts with its feet just
touching, and while the contacts load (their 4 ms time constant) friction holds nothing.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.robot import resolve_robot

FRICTION_ROBOTS = ("planar_fastkit_friction", "light_bases_friction")

#: Slip onset: the base's speed passes 1e-5 m/s (``sim.sliding``'s departure speed: 30x the creep
#: speed at 97 % of mu_f N). Issue 13 asks the onset within 1 % of mu_f N; measured 0.02 %.
ONSET_SPEED = 1e-5
ONSET_TOL = 0.01
#: Creep: held at 90 % of mu_f N for 2 s a base moves < 0.1 mm (issue 13; measured ~1e-7 m).
CREEP_FRACTION, CREEP_T, CREEP_TOL = 0.9, 2.0, 1e-4
SETTLE_T = 0.1    # s: 25 contact time constants


def _floating_model(robot, options=mjcf.DEFAULT_OPTIONS):
    m = mjcf.build_model(robot, options=options)
    d = mjcf.make_data(m)
    idx = mjcf.model_index(m, robot)
    m.body_gravcomp[idx.platform_body] = 1.0          # the platform floats: no cable load on the bases
    return m, d, idx


def _pull(m, d, idx, base, force_of_t, T):
    """Apply force_of_t(t) (N, +x) on the base's slide for T s; (t (N,), displacement (N,), speed (N,))."""
    dof, q = idx.base_dof[base, 0], idx.base_qpos[base, 0]
    x0 = float(d.qpos[q])
    n = int(round(T / m.opt.timestep))
    t, x, v = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        t[k] = k * m.opt.timestep
        d.qfrc_applied[dof] = force_of_t(t[k])
        mujoco.mj_step(m, d)
        x[k], v[k] = d.qpos[q] - x0, d.qvel[dof]
    return t, x, v


def test_friction_model_has_coulomb_feet_wheels_and_a_force_drive():
    robot = resolve_robot("planar_fastkit_friction")
    assert mjcf.base_holds(robot) == ("friction", "friction")
    m = mjcf.build_model(robot)
    d = mjcf.make_data(m)
    idx = mjcf.model_index(m, robot)
    feet = idx.foot_geom
    passive, active = feet[idx.foot_base == 0], feet[idx.foot_base == 1]
    assert np.all(m.geom_condim[passive] == 3) and np.all(m.geom_friction[passive, 0] == 0.5)
    assert np.all(m.geom_condim[active] == 1)            # wheels rolling along x: no sliding friction
    assert np.all(m.geom_priority[feet] == 1)            # the foot's mu_f, not the max with the floor's
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 100.0
    assert not d.eq_active[idx.brake_equality].any()     # no brake: friction and the drive hold them
    a = idx.drive_actuator[1]
    assert m.actuator_gainprm[a, 0] == 1.0 and m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
    assert tuple(m.actuator_ctrlrange[a]) == (-300.0, 300.0) and d.ctrl[a] == 0.0


def test_rigid_option_builds_the_paper_model_exactly():
    """base_hold = 'rigid' of a friction robot is the frictionless robot's model, element for element."""
    fr = resolve_robot("planar_fastkit_friction")
    plain = resolve_robot("planar_fastkit")
    rigid = dataclasses.replace(mjcf.DEFAULT_OPTIONS, base_hold="rigid")
    xml = mjcf.build_spec(fr, options=rigid).to_xml().replace(fr.name, plain.name)
    assert xml == mjcf.build_spec(plain).to_xml()
    assert mjcf.base_holds(plain) == ("rigid", "rigid")   # no friction: built as before ("auto")


def test_bad_base_hold_is_refused_with_the_fix():
    plain = resolve_robot("planar_fastkit")
    with pytest.raises(mjcf.ModelBuildError, match=r"bases\[0\]\.friction: .*give it 'friction = \.\.\.'"):
        mjcf.build_model(plain, options=dataclasses.replace(mjcf.DEFAULT_OPTIONS, base_hold="friction"))
    with pytest.raises(mjcf.ModelBuildError, match=r"base_hold: unknown base hold 'glued'; use one of"):
        mjcf.base_holds(plain, dataclasses.replace(mjcf.DEFAULT_OPTIONS, base_hold="glued"))


@pytest.mark.parametrize("name", FRICTION_ROBOTS)
@pytest.mark.parametrize("phase", [0.0, 0.37, 0.71])
def test_slip_onset_within_1_percent_of_mu_N(name, phase, record_property):
    """A passive friction-held base pulled by a force ramped at 1 % of mu_f N per second slips at
    mu_f N: the speed departs within ONSET_TOL. ``phase`` (of a step) shifts the ramp against the
    steps, so that the onset is not read at the same sub-step point every time (DESIGN.md)."""
    robot = resolve_robot(name)
    m, d, idx = _floating_model(robot)
    b = robot.bases[0]
    limit = b.friction * b.mass * robot.gravity
    dt = m.opt.timestep
    t0 = 0.2 + phase * dt                                 # 0.1 s at rest, 0.1 s at 97 %, then the ramp
    rate = 0.01 * limit

    def force(t):
        return 0.0 if t < SETTLE_T else 0.97 * limit + rate * max(t - t0, 0.0)

    t, x, v = _pull(m, d, idx, 0, force, 0.2 + 0.05 / 0.01)
    k = int(np.flatnonzero(v > ONSET_SPEED)[0])
    t_on = t[k - 1] + (ONSET_SPEED - v[k - 1]) / (v[k] - v[k - 1]) * dt
    err = force(t_on) / limit - 1.0
    record_property("slip_onset_error", float(err))
    print(f"\n{name} phase {phase}: slip onset at {100 * err:+.4f} % of mu_f N")
    assert abs(err) < ONSET_TOL
    held = (t >= SETTLE_T) & (t < t0)
    assert np.abs(x[held] - x[held][0]).max() < 1e-6      # held at 97 % before the ramp


@pytest.mark.parametrize("name", FRICTION_ROBOTS)
def test_friction_held_base_does_not_creep_at_90_percent(name, record_property):
    robot = resolve_robot(name)
    m, d, idx = _floating_model(robot)
    b = robot.bases[0]
    load = CREEP_FRACTION * b.friction * b.mass * robot.gravity
    t, x, _ = _pull(m, d, idx, 0, lambda t: load if t >= SETTLE_T else 0.0, SETTLE_T + CREEP_T)
    held = t >= SETTLE_T
    creep = float(np.abs(x[held] - x[held][0]).max())
    record_property("creep_m", creep)
    print(f"\n{name}: creep {creep:.3g} m in {CREEP_T} s at {CREEP_FRACTION:.0%} of mu_f N")
    assert creep < CREEP_TOL


def test_pyramidal_cone_creeps_more_the_reason_for_elliptic():
    """The documented cone choice: pyramidal (impratio 1) creeps two orders more at 97 % of mu_f N."""
    robot = resolve_robot("planar_fastkit_friction")
    b = robot.bases[0]
    load = 0.97 * b.friction * b.mass * robot.gravity
    creep = {}
    for cone, imp in (("ELLIPTIC", 100.0), ("PYRAMIDAL", 1.0)):
        opts = dataclasses.replace(mjcf.DEFAULT_OPTIONS, cone=int(getattr(mujoco.mjtCone, f"mjCONE_{cone}")),
                                   impratio=imp)
        m, d, idx = _floating_model(robot, opts)
        t, x, _ = _pull(m, d, idx, 0, lambda t: load if t >= SETTLE_T else 0.0, SETTLE_T + 0.5)
        held = t >= SETTLE_T
        creep[cone] = float(np.abs(x[held] - x[held][0]).max())
    print(f"\ncreep in 0.5 s at 97 % of mu_f N: {creep}")
    assert creep["PYRAMIDAL"] > 30 * creep["ELLIPTIC"]
