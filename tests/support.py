"""Shared test helpers: robot variants and seeded configuration samplers."""

from __future__ import annotations

import copy
import tomllib

import numpy as np

from mcdpr_sim.robot import ROBOTS_DIR, Robot, robot_from_dict

DEFAULT_FILE = ROBOTS_DIR / "planar_fastkit.toml"


def default_dict() -> dict:
    return tomllib.loads(DEFAULT_FILE.read_text())


def variant(**changes) -> Robot:
    """The default robot with changes: base_mass (kg), tau_min / tau_max (N) on every cable."""
    d = copy.deepcopy(default_dict())
    if "base_mass" in changes:
        for b in d["bases"]:
            b["mass"] = changes["base_mass"]
    for key in ("tau_min", "tau_max"):
        if key in changes:
            for c in d["cables"]:
                c[key] = changes[key]
    return robot_from_dict(d, source="variant")


def many_cable_robot(q: int, base_mass: float = 8.0, friction: float | None = None) -> Robot:
    """The default layout with q = 4 .. 8 cables, added in this order: base 1's middle exit
    (y = 1.4 m) to (-0.15, 0), base 2's to (0.15, 0), base 1's high exit (y = 1.7 m) to
    (-0.05, 0.1), base 2's to (0.05, 0.1); base masses in kg and, optionally, friction-held
    bases (mu_f)."""
    d = copy.deepcopy(default_dict())
    d["bases"][0]["exits"].update(middle=[0.35, 1.4], high=[0.35, 1.7])
    d["bases"][1]["exits"].update(middle=[-0.35, 1.4], high=[-0.35, 1.7])
    d["platform"]["attachments"].update(mid_left=[-0.15, 0.0], mid_right=[0.15, 0.0], top_left=[-0.05, 0.1],
                                        top_right=[0.05, 0.1])
    c0 = d["cables"][0]
    extra = [dict(c0, name="c31", base="mb1", exit="middle", attachment="mid_left"),
             dict(c0, name="c32", base="mb2", exit="middle", attachment="mid_right"),
             dict(c0, name="c41", base="mb1", exit="high", attachment="top_left"),
             dict(c0, name="c42", base="mb2", exit="high", attachment="top_right")]
    d["cables"] += extra[:q - 4]
    for b in d["bases"]:
        b["mass"] = base_mass
        if friction is not None:
            b["friction"] = friction
    return robot_from_dict(d, source=f"{q} cables")


def sample_configs(rng: np.random.Generator, n: int, phi_max: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """rho (n, 2) and pose (n, 3) with the platform between the exits of the default layout."""
    rho2 = rng.uniform(1.6, 4.0, n)
    lo, hi = 0.35 + 0.2, rho2 - 0.35 - 0.2           # keep the corners off the exit lines
    x = lo + (hi - lo) * rng.uniform(0.0, 1.0, n)
    y = rng.uniform(0.3, 1.9, n)
    phi = rng.uniform(-phi_max, phi_max, n)
    return np.stack([np.zeros(n), rho2], -1), np.stack([x, y, phi], -1)


def sample_wrenches(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    """Wrenches (n, 3) N, N, N m around the weight of a few kg: a mix inside and outside the AWS."""
    return np.stack([rng.uniform(-40, 40, n), rng.uniform(-30, 80, n), rng.uniform(-8, 8, n)], -1) * scale


#: Standard deviation (8-bit levels, over the RGB of an axes' plot area) below which it is blank,
#: and the least fraction of its pixels that must be inked (30 levels off white). A blank axes with
#: a grid measures 3.3 and 0.01 %; the sparsest quick paper-case figure (the Pareto front's dots)
#: 15.4 and 1.0 %, the others 32-101 and 6-100 %.
MIN_PLOT_STD = 8.0
MIN_INKED = 0.003


def plot_areas(fig) -> list[tuple[object, float, float]]:
    """(axes, std, inked fraction) of each axes' plot area of a drawn matplotlib figure (a 2 px
    border left out: the frame)."""
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float)
    H = rgba.shape[0]
    out = []
    for ax in fig.axes:
        b = ax.get_window_extent()
        crop = rgba[int(H - b.y1) + 2:int(H - b.y0) - 2, int(b.x0) + 2:int(b.x1) - 2]
        out.append((ax, float(crop.std()), float((np.abs(crop - 255.0).max(-1) > 30).mean())))
    return out


def analytic_tipping_time(robot: Robot, rho, pose, ramp, tau_ref) -> float:
    """s, when base 2's left-contact tipping moment (Eq. 7) of the classic distribution of the
    ramp's wrench w(t) crosses zero (bisection to 10 s / 2^50)."""
    from mcdpr_sim.analytic import statics
    from mcdpr_sim.control.tension import Mode, distribute

    def m_left(t):
        tau = distribute(robot, rho, pose, ramp(t), mode=Mode.CLASSIC, tau_ref=tau_ref).tau
        return statics.tipping_moments(robot, rho, pose, tau)[0][1]
    lo, hi = ramp.t_start, ramp.t_start + 10.0
    assert m_left(lo) < 0 < m_left(hi)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if m_left(mid) <= 0 else (lo, mid)
    return hi


def reduced_task(points=12, t_step=0.25, rho_step=0.004):
    """The paper task on a coarser grid (maps' equality tests: it does not depend on the grid size)."""
    import dataclasses

    from planners.task import default_task

    task = default_task()
    return dataclasses.replace(task, segments=tuple(dataclasses.replace(s, n_points=points) for s in task.segments),
                               t_step=t_step, rho_step=rho_step)


def assert_same_maps(a, b):
    """Two EfficiencyMaps equal bit for bit (lines, dtypes, feasible intervals, computed cells)."""
    for which in ("mu", "nu"):
        for f in ("a", "b", "x_lo", "x_hi", "n_lines"):
            x, y = getattr(getattr(a, which), f), getattr(getattr(b, which), f)
            assert x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y), (which, f)
        assert getattr(a, which).x_range == getattr(b, which).x_range
    assert np.array_equal(a.n_computed, b.n_computed) and a.n_configurations == b.n_configurations
