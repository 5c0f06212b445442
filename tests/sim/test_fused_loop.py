"""The fused closed loop (``SimOptions(fused=True)``, the default) against the per-step Python
path it replaced (``fused=False``, kept as the reference): every array of the log bit-identical
(``np.array_equal``), the events, the stop and the header equal.

Tolerance: none. The fused loop does the same floating-point operations in the same order (the
references vectorised element by element, the PD and the drive commands in numba without
fast-math, the distribution the same compiled kernel, the clearances MuJoCo's plane-sphere
distance), so any difference is a bug, not round-off.

Cases: a plan of the paper case (ideal cables over the whole plan, the picked object's mass
change included; elastic cables over its first second), static wrench ramps (the light-base
tipping case: infeasible steps in TIPPING mode, a base lifting in CLASSIC mode), a friction
robot (wheel drive, base motion), a twist ramp, a wrench program that turns non-finite (the
stop), and steps sent to the numpy distribution (the kernel's decline path) at the same steps
in both loops (ideal, elastic and friction: there the Python winch and wheel paths too).
"""

import dataclasses

import numpy as np
import pytest

from mcdpr_sim import mjcf
from mcdpr_sim.control.tension import Mode, Status, fast_distributor
from mcdpr_sim.robot import ROBOTS_DIR, default_robot, load_robot
from mcdpr_sim.sim import runner as sim
from mcdpr_sim.sim.events import Cause
from planners.dp import solve
from planners.export import plan_dict, write_plan
from planners.maps import build_maps
from planners.paper_case import QUICK_RHO_STEP
from planners.task import default_task

TIMES = (8.0, 3.0)          # s: a feasible pair of the paper case (as tests/sim/test_sim.py)


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    """A quick plan of the paper case (rho_2 grid 10 mm, the planner's quick mode) written by the exporter."""
    robot = default_robot()
    task = dataclasses.replace(default_task(), t_step=0.5)
    maps = build_maps(robot, task, rho_step=QUICK_RHO_STEP, workers=1)
    scheme = solve(maps, TIMES, robot.bases[1].rho_dot_max, task.dwell)
    assert scheme.feasible
    path = tmp_path_factory.mktemp("plans") / "paper.json"
    write_plan(path, plan_dict(robot, task, maps.samples, scheme, QUICK_RHO_STEP, label="test"))
    return path


def assert_same_run(a: sim.SimResult, b: sim.SimResult) -> None:
    """Logs bit-identical (every array, same keys in the same order), events, stop and header equal."""
    assert list(a.log) == list(b.log)
    differ = [k for k in a.log if not (a.log[k].dtype == b.log[k].dtype and np.array_equal(a.log[k], b.log[k]))]
    assert not differ, f"log arrays differ: {differ}"
    assert a.stop == b.stop
    assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]
    assert a.header == b.header


def both(run, *args, options: sim.SimOptions | None = None, **kw):
    """(fused, stepwise) runs of ``run(*args, **kw)`` with ``options`` (default SimOptions())."""
    options = sim.SimOptions() if options is None else options
    return (run(*args, options=dataclasses.replace(options, fused=True), **kw),
            run(*args, options=dataclasses.replace(options, fused=False), **kw))


def test_plan_run_is_bit_identical(plan_file):
    robot = default_robot()
    fused, stepwise = both(sim.run_plan, robot, plan_file)
    assert_same_run(fused, stepwise)
    assert fused.stop.reason == "completed"
    assert len(np.unique(fused.log["platform_mass"])) == 2          # the picked object: mass changed mid-run


def test_plan_run_with_elastic_cables_is_bit_identical(plan_file):
    fused, stepwise = both(sim.run_plan, default_robot(), plan_file, duration=1.0,
                           options=sim.SimOptions(cable_model="elastic"))
    assert_same_run(fused, stepwise)
    assert "winch_torque" in fused.log


def _tipping_case():
    robot = load_robot(ROBOTS_DIR / "light_bases.toml")
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho)
    ramp = sim.WrenchRamp((0.0, robot.platform.mass * robot.gravity, 0.0), (1.0, 0.0, 0.0), 5.0, t_start=0.2)
    return robot, rho, pose, ramp


@pytest.mark.parametrize("mode", [Mode.TIPPING, Mode.CLASSIC])
def test_static_wrench_ramp_is_bit_identical(mode):
    """A fast ramp (20 N/s): TIPPING leaves the AWS (hundreds of infeasible steps, the kernel's
    fallback; the run ends diverging), CLASSIC tips the light base (the run ends fallen)."""
    robot, rho, pose, ramp = _tipping_case()
    ramp = dataclasses.replace(ramp, rate=20.0)
    fused, stepwise = both(sim.run_scenario, robot, rho, pose, ramp, mode=mode, duration=1.6, tau_ref=np.zeros(4))
    assert_same_run(fused, stepwise)
    assert fused.log["active"].any()
    if mode is Mode.TIPPING:
        assert np.count_nonzero(fused.log["status"] == Status.INFEASIBLE) > 100
    else:
        assert fused.events_of(Cause.TIPPING)


def test_wrench_program_without_at_times_and_a_non_finite_wrench_stop():
    robot, rho, pose, ramp = _tipping_case()

    def program(t):                   # a plain callable (evaluated per time before the loop), NaN after 0.3 s
        return ramp(t) if t < 0.3 else np.array([np.nan, 0.0, 0.0])

    fused, stepwise = both(sim.run_scenario, robot, rho, pose, program, duration=0.5)
    assert_same_run(fused, stepwise)
    assert fused.stop.reason == "instability" and "non-finite commanded wrench" in fused.stop.detail


def test_friction_robot_is_bit_identical():
    robot = load_robot(ROBOTS_DIR / "planar_fastkit_friction.toml")
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho)
    hold = sim.WrenchRamp((0.0, robot.platform.mass * robot.gravity, 0.0), (1.0, 0.0, 0.0), 20.0, t_start=0.1)
    fused, stepwise = both(sim.run_scenario, robot, rho, pose, hold, duration=0.6)
    assert_same_run(fused, stepwise)
    assert "drive_force" in fused.log
    motion = sim.BaseTrapezoid(distance=0.1, speed=0.1, accel=0.5, t_start=0.1)
    fused, stepwise = both(sim.run_base_motion, robot, rho, pose, motion, duration=0.8)
    assert_same_run(fused, stepwise)
    assert np.ptp(fused.log["rho_dot_ref"][:, robot.active_base]) > 0


def test_twist_ramp_is_bit_identical():
    robot = default_robot()
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho)
    fused, stepwise = both(sim.run_twist_ramp, robot, rho, pose, (1.0, 0.0, 0.0), 0.5, duration=0.5)
    assert_same_run(fused, stepwise)


@pytest.mark.parametrize("robot_file, cables", [("light_bases.toml", "ideal"), ("planar_fastkit.toml", "elastic"),
                                                ("planar_fastkit_friction.toml", "ideal")])
def test_declined_steps_take_the_numpy_distribution_in_both_loops(monkeypatch, robot_file, cables):
    """The compiled distribution declines (-1: a zero-length cable, a singular W, odd inputs) at the
    same steps in both loops; both then take the numpy closed form (and, elastic or friction, the
    Python winch controller and drive or wheel drive), and the logs stay identical."""
    robot = load_robot(ROBOTS_DIR / robot_file)
    rho = robot.default_rho()
    pose = mjcf.default_pose(robot, rho)
    ramp = sim.WrenchRamp((0.0, robot.platform.mass * robot.gravity, 0.0), (1.0, 0.0, 0.0), 5.0, t_start=0.2)
    options = sim.SimOptions(cable_model=cables)
    steps = 600
    declined = {n for n in range(steps) if n % 97 == 5}
    first = 1 if cables == "elastic" else 0        # the elastic build distributes once (the drums' tensions)
    fast = fast_distributor(robot, Mode.TIPPING)   # the controller's (cached per robot and mode)
    real_kernel, real_step = fast._kernel, sim.lk.control_step
    calls = [0]

    def fused_step(n, *args):
        code = real_step(n, *args)
        return sim.lk.DECLINED if code == sim.lk.OK and n in declined else code

    def fused_kernel(*args):                       # the fused loop asks it on declined steps only
        calls[0] += 1
        return real_kernel(*args) if calls[0] <= first else (-1, 0.0, 0.0, 0)

    monkeypatch.setattr(sim.lk, "control_step", fused_step)
    monkeypatch.setattr(fast, "_kernel", fused_kernel)
    fused = sim.run_scenario(robot, rho, pose, ramp, duration=steps * 1e-3,
                             options=dataclasses.replace(options, fused=True))
    monkeypatch.undo()
    assert calls[0] == first + len(declined)
    calls[0] = 0

    def stepwise_kernel(*args):
        n = calls[0] - first
        calls[0] += 1
        return (-1, 0.0, 0.0, 0) if n in declined else real_kernel(*args)

    monkeypatch.setattr(fast, "_kernel", stepwise_kernel)
    stepwise = sim.run_scenario(robot, rho, pose, ramp, duration=steps * 1e-3,
                                options=dataclasses.replace(options, fused=False))
    assert calls[0] == first + steps
    assert_same_run(fused, stepwise)


def test_a_source_without_a_table_is_asked_per_step(plan_file, monkeypatch):
    """A source whose ``precompute`` returns None (its references depend on the state) takes the
    fused loop's per-step path: the same log."""
    monkeypatch.setattr(sim.PlanReference, "precompute", lambda self, times: None)
    for cables in ("ideal", "elastic"):
        fused, stepwise = both(sim.run_plan, default_robot(), plan_file, duration=0.5,
                               options=sim.SimOptions(cable_model=cables))
        assert_same_run(fused, stepwise)


def test_the_reference_table_equals_the_per_step_references(plan_file):
    """``PlanReference.precompute`` (vectorised) gives ``at``'s values at every step, bit for bit."""
    robot = default_robot()
    plan = sim.load_checked_plan(plan_file, robot)
    source = sim.PlanReference(robot, plan, 0.1)
    times = -0.05 + np.arange(12000) * 1e-3
    table = source.precompute(times)
    step = sim._tabulate(source, times)
    for key in sim._TABLE_KEYS:
        if table[key] is None:
            assert step[key] is None
        else:
            assert np.array_equal(table[key], step[key]), key
