"""The fused map kernel (``planners._fused_kernels``) = the staged path (``_aws_halfspaces`` + ``_lines``),
bit for bit: default robot, a friction robot with a finite accel_max (worst case over +-A), the
asymmetric robot."""


import numpy as np
import pytest
from support import assert_same_maps, reduced_task

from mcdpr_sim.robot import default_robot
from mcdpr_sim.robot.description import load_robot
from mcdpr_sim.robot.shipped import ROBOTS_DIR
from planners.maps import _aws_halfspaces, _lines, build_maps
from planners.task import task_from_dict




@pytest.mark.parametrize("name", ["planar_fastkit", "planar_fastkit_friction", "asymmetric"])
def test_fused_maps_equal_the_staged_path(name):
    robot = default_robot() if name == "planar_fastkit" else load_robot(ROBOTS_DIR / f"{name}.toml")
    task = reduced_task()
    fused = build_maps(robot, task, workers=1, fused=True, chunk=1000)        # several batches, ragged blocks
    staged = build_maps(robot, task, workers=1, fused=False)
    assert_same_maps(fused, staged)
    # Not vacuous: feasible and infeasible cells, several lines, and (friction) the worst case over +-A.
    for lines in (fused.mu, fused.nu):
        ok = lines.x_lo <= lines.x_hi
        assert ok.any() and (~ok).any() and lines.n_lines.max() >= 2
    if name == "planar_fastkit_friction":
        # The robot's 0.5 m/s^2 leaves these maps' envelopes unchanged; 5 m/s^2 moves them.
        assert np.isfinite(fused.accel_max)
        hard = build_maps(robot, task, workers=1, accel_max=5.0)
        assert_same_maps(hard, build_maps(robot, task, workers=1, accel_max=5.0, fused=False))
        quasi = build_maps(robot, task, workers=1, accel_max=np.inf)
        assert (hard.mu.x_lo <= hard.mu.x_hi).sum() < (quasi.mu.x_lo <= quasi.mu.x_hi).sum()
        assert_same_maps(build_maps(robot, task, workers=1, accel_max=np.inf, fused=False), quasi)


def test_fused_maps_with_workers_and_degenerate_poses_equal_the_staged_path():
    """Two worker processes; a path through the exit points' height (degenerate and empty sets)."""
    robot = default_robot()
    task = task_from_dict({
        "name": "high", "path": {"points": [[0.55, 0.80], [1.40, 2.60], [1.80, 0.60]]},
        "segments": [{"mass": 1.0, "points": 9}, {"mass": 2.5, "points": 9}],
        "time": {"t_max": 6.0, "t_step": 0.5}, "planner": {"rho_step": 0.01},
        "rws": {"box": [1.0, 2.0, 0.1]}, "rts": {"box": [0.02, 0.01, 0.05]}})
    assert_same_maps(build_maps(robot, task, workers=2, fused=True, chunk=500),
                     build_maps(robot, task, workers=1, fused=False))


def test_fused_needs_four_cables():
    robot = load_robot(ROBOTS_DIR / "six_cables.toml")
    with pytest.raises(ValueError, match="4 cables"):
        build_maps(robot, reduced_task(), fused=True)


def test_assembled_maps_hold_each_configurations_lines():
    """The assembled (K, N, L) maps hold, cell by cell, the lines of one staged batch of every
    configuration (``_aws_halfspaces`` + ``_lines`` on all at once), padding elsewhere."""
    robot, task = default_robot(), reduced_task(points=6, rho_step=0.01)
    maps = build_maps(robot, task, workers=1, chunk=700)
    k = np.repeat(np.arange(maps.samples.n_points), maps.n_computed)
    r = np.concatenate([np.arange(n) for n in maps.n_computed])
    rho = np.broadcast_to(maps.rho_fixed, (len(k), 2)).copy()
    rho[:, maps.active] = maps.rho_grid[r]
    c, e = maps.samples.wrench_affine()
    a, b, lo, hi = _lines(*_aws_halfspaces(robot, rho, maps.samples.pose[k], maps.active, maps.accel_max), c[k], e[k],
                          np.array(task.rws_box), maps.mu.x_range, 2)
    w = a.shape[1]
    assert w == maps.mu.a.shape[2] and np.array_equal(maps.mu.a[k, r], a) and np.array_equal(maps.mu.b[k, r], b)
    assert np.array_equal(maps.mu.x_lo[k, r], lo) and np.array_equal(maps.mu.x_hi[k, r], hi)
    beyond = np.arange(len(maps.rho_grid))[None, :] >= maps.n_computed[:, None]
    assert beyond.any() and np.all(maps.mu.a[beyond] == np.inf) and np.all(maps.mu.x_hi[beyond] == -np.inf)
    assert np.array_equal(maps.mu.n_lines, np.isfinite(maps.mu.a).sum(-1).max(-1))
