"""The committed model files under models/ (menagerie layout: robot XML, scene XML, README),
their regeneration and the check that they are current."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from mcdpr_sim.mjcf.build import (
    DEFAULT_OPTIONS,
    XML_DIGITS,
    PhysicsOptions,
    _add_scene,
    _fail,
    build_spec,
    default_pose,
)
from mcdpr_sim.mjcf.names import PLATFORM_JOINTS
from mcdpr_sim.robot import MODELS_DIR, ROBOTS_DIR, Robot, load_robot  # noqa: F401 (MODELS_DIR: API)

#: Robots whose models are committed under models/ (scenarios/robots/<name>.toml).
MODEL_ROBOTS = ("planar_fastkit", "light_bases", "tension_floor", "asymmetric", "six_cables", "two_active")




REGENERATE = "make models"


def static_tensions(robot: Robot) -> np.ndarray:
    """Cable tensions (q,) N that hold the platform at rest at the file's configuration
    (``default_pose``): the controller's distribution (``control.tension.distribute``, tipping
    mode) of the platform's weight. The committed models put them in their ``initial``
    keyframe's ctrl, so that a model opened in a viewer stands (the platform stays put)."""
    from mcdpr_sim.control.tension import Mode, distribute  # the generator's use of the controller

    rho = robot.default_rho()
    pose = default_pose(robot, rho)
    w = np.array([0.0, robot.platform.mass * robot.gravity, 0.0])
    sol = distribute(robot, rho, pose, w, mode=Mode.TIPPING)
    if not sol.found:
        raise _fail(robot.source or robot.name, "no tensions hold the platform at the file's configuration "
                    f"(rho = {rho.tolist()}, pose = {pose.tolist()})",
                    "move the bases (rho) or check the tension limits")
    a = robot.arrays
    tau = np.asarray(sol.tau, float)
    # A cable at its lower limit up to round-off (1e-14 N from the distribution's projection) is
    # written as that limit: the keyframe's few significant digits cannot round-trip 1e-14.
    return np.where(np.abs(tau - a.tau_min) <= 1e-9 * np.maximum(np.abs(a.tau_max), 1.0), a.tau_min, tau)


#: The scene's hold on the platform's rotation (a joint equality ``phi = phi_0``, soft). With the
#: cables as constant-force motors the platform's translation is stable at the static tensions (a
#: sum of tau_i L_i is convex in position) but its rotation is not (crossed cables): without the
#: hold a model opened in a viewer turns over within a second. The simulator's models have no hold
#: (their controller keeps phi).
VIEWER_HOLD = "hold_platform_phi"
VIEWER_HOLD_SOLREF = (0.02, 1.0)


def _viewer_hold_xml() -> str:
    return (f'  <equality>\n    <joint name="{VIEWER_HOLD}" joint1="{PLATFORM_JOINTS[2]}" '
            f'solref="{VIEWER_HOLD_SOLREF[0]:g} {VIEWER_HOLD_SOLREF[1]:g}"/>\n  </equality>\n')


def committed_model(robot: Robot, options: PhysicsOptions = DEFAULT_OPTIONS) -> mujoco.MjModel:
    """The in-memory model the committed ``scene.xml`` of ``robot`` compiles to: ``build_model``
    with the static tensions in the keyframe and the scene's rotation hold (``VIEWER_HOLD``)."""
    spec = build_spec(robot, options=options, key_tension=static_tensions(robot))
    eq = spec.add_equality()
    eq.name, eq.type, eq.objtype = VIEWER_HOLD, mujoco.mjtEq.mjEQ_JOINT, mujoco.mjtObj.mjOBJ_JOINT
    eq.name1, eq.solref = PLATFORM_JOINTS[2], list(VIEWER_HOLD_SOLREF)
    return spec.compile()


def scene_xml(robot: Robot, robot_file: str) -> str:
    """Text of ``scene.xml``: floor, lights, cameras, the platform's rotation hold (``VIEWER_HOLD``)
    and an include of ``robot_file``."""
    spec = mujoco.MjSpec()
    spec.modelname = f"{robot.name} scene"
    _add_scene(spec, robot)
    xml = spec.to_xml()
    head, sep, rest = xml.partition("\n")
    body, end, tail = rest.rpartition("</mujoco>")
    return f'{head}{sep}  <include file="{robot_file}"/>\n\n{body}{_viewer_hold_xml()}{end}{tail}'


def robot_xml(robot: Robot, options: PhysicsOptions = DEFAULT_OPTIONS) -> str:
    """Text of ``<robot>.xml``: the robot at its file configuration, no floor/lights/cameras;
    its keyframe holds the static tensions (``static_tensions``)."""
    return build_spec(robot, scene=False, options=options, key_tension=static_tensions(robot)).to_xml()


def _purpose(robot_file: str) -> list[str]:
    """The leading comment block of the robot file (what the robot is for), as text lines."""
    path = Path(robot_file)
    if not robot_file or not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        out.append(line.lstrip("#").strip())
    return out + [""] if out else []


def _readme(robot: Robot, source: str, model: mujoco.MjModel, options: PhysicsOptions) -> str:
    rho = robot.default_rho()
    pose = default_pose(robot, rho)
    tau = np.asarray(model.key_ctrl[0, :robot.n_cables])
    lines = [
        f"# {robot.name}",
        "",
        *_purpose(robot.source),
        f"MuJoCo model of the planar MCDPR described in `{source}`, generated by",
        "`mcdpr_sim/mjcf/` with `mujoco.MjSpec`. Do not edit: regenerate with",
        "",
        "```",
        REGENERATE,
        "```",
        "",
        "(`tests/mjcf/test_models_current.py` fails when these files are out of date.)",
        "",
        "**It stands on its own.** Open `scene.xml` in MuJoCo's viewer (`python -m mujoco.viewer",
        f"--mjcf models/{robot.name}/scene.xml`) and load the keyframe `initial` (the viewer's",
        "Simulation > Key, or `mj_resetDataKeyframe`): its ctrl holds the cables at the static tensions",
        f"of that pose, {', '.join(f'{c.name} {t:.4g} N' for c, t in zip(robot.cables, tau))}",
        "(the controller's distribution of the platform's weight), and `scene.xml` adds a soft hold",
        f"`{VIEWER_HOLD}` on the platform's rotation: with constant cable tensions the platform's",
        "translation is stable but its rotation is not (crossed cables), and without the hold it turns",
        "over within a second. So the platform stays put (`tests/mjcf/test_models_current.py`: < 1 mm",
        "in 2 s) and swings back when pushed. A plain reset (ctrl = 0) lets it fall: the cables are",
        "force sources, and only a controller keeps it up along a motion (`mcdpr simulate`, `mcdpr view`,",
        "which build the model in memory without the hold). Untick the hold under the viewer's",
        "Equality panel to see the rotation instability.",
        "",
        "| file | contents |",
        "|---|---|",
        f"| `{robot.name}.xml` | the robot: bases, platform, cable tendons, tension motors, base drive/brake, options |",
        "| `scene.xml` | floor, sky, light, cameras (`overview`, `platform_track`), the platform's rotation hold, "
        "includes the robot |",
        "",
        "## How it was derived",
        "",
        "- Paper frame (x, y up, CCW) maps to MuJoCo's x-z plane with gravity -z; hinges",
        "  turn about -y so their qpos is the paper CCW angle (`mcdpr_sim/mjcf/frames.py`).",
        "- Slide qpos are world coordinates (joint `ref`), so qpos = (rho_j, 0, tilt_j) per",
        "  base and (x, y, phi) for the platform.",
        f"- Initial configuration (keyframe `initial`): rho = {np.round(rho, 6).tolist()} m,",
        f"  pose = {np.round(pose, 6).tolist()} (m, m, rad).",
        "- Bases: the file's mass and centre of gravity; a sphere foot (radius "
        f"{options.foot_radius} m) per contact point, its lowest point on the contact.",
        "- Cables: a spatial tendon exit site -> attachment site, a `motor` with gear -1:",
        "  ctrl = tension (N), ctrlrange [0, tau_max]; tau_min is kept by the controller.",
        "- Active base: position servo `drive_<base>` on its slide x (ctrl = rho in m);",
        "  every base: joint equality `brake_<base>` holding rho (engaged on passive bases,",
        "  a released parking brake on the active one).",
        f"- Options: dt = {options.timestep} s, implicitfast, Newton, tolerance {options.tolerance:g},",
        f"  elliptic cones, impratio {options.impratio:g}, frictionless feet (condim "
        f"{options.foot_condim}), foot solref {list(options.foot_solref)}, solimp {list(options.foot_solimp)}.",
        "",
        "## Validation",
        "",
        "`tests/mjcf/test_mjcf.py` checks this model against the analytic model: tendon lengths and",
        "W from the tendon Jacobian to 1e-9, foot normal forces within 0.1 % of the base weight,",
        "tipping moments (Eq. 7) and the tipping onset; the option choice is measured by",
        "`scenarios/mjcf_contact_options.py` (numbers in `mcdpr_sim.mjcf.PhysicsOptions`).",
        "Reset with the `initial` keyframe (`mcdpr_sim.mjcf.make_data`): it also sets the",
        "drive's ctrl to the initial rho (a plain reset leaves ctrl = 0, clamped to rho_min).",
        "",
        "## Counts",
        "",
        f"nbody {model.nbody} (world included), njnt {model.njnt}, nq {model.nq}, ntendon {model.ntendon}, "
        f"nu {model.nu}, neq {model.neq}, ngeom {model.ngeom}, nsite {model.nsite}, ncam {model.ncam}.",
        "",
    ]
    return "\n".join(lines)


def model_files(robot: Robot, source: str, options: PhysicsOptions = DEFAULT_OPTIONS) -> dict[str, str]:
    """The generated files of one model: {relative file name: text}."""
    robot_file = f"{robot.name}.xml"
    model = committed_model(robot, options)
    return {
        robot_file: robot_xml(robot, options),
        "scene.xml": scene_xml(robot, robot_file),
        "README.md": _readme(robot, source, model, options),
    }


#: MjModel fields that must be identical between the written files and build_model.
COMPARED_FIELDS = (
    "qpos0", "body_pos", "body_quat", "body_mass", "body_inertia", "body_ipos", "body_iquat",
    "jnt_type", "jnt_axis", "jnt_pos", "dof_damping", "dof_armature",
    "geom_type", "geom_pos", "geom_size", "geom_condim", "geom_priority", "geom_friction",
    "geom_solref", "geom_solimp", "geom_contype", "geom_conaffinity",
    "site_pos", "tendon_length0", "actuator_gear", "actuator_gainprm", "actuator_biasprm",
    "actuator_ctrlrange", "actuator_trntype", "eq_data", "eq_active0", "eq_solref", "eq_solimp",
    "key_qpos", "key_ctrl", "cam_pos", "cam_quat", "cam_mode",
)


def model_differences(a: mujoco.MjModel, b: mujoco.MjModel) -> list[str]:
    """Names of COMPARED_FIELDS and options that differ (exact comparison) between two models."""
    out = [f for f in COMPARED_FIELDS if not np.array_equal(getattr(a, f), getattr(b, f))]
    for f in ("timestep", "gravity", "integrator", "solver", "cone", "impratio", "tolerance",
              "iterations", "ls_iterations"):
        if not np.array_equal(getattr(a.opt, f), getattr(b.opt, f)):
            out.append(f"opt.{f}")
    return out


def write_model_files(robot: Robot, out_dir: str | Path, source: str | None = None,
                      options: PhysicsOptions = DEFAULT_OPTIONS) -> Path:
    """Write ``out_dir/<robot.name>/{<robot.name>.xml, scene.xml, README.md}``; returns that folder.

    Raises ModelBuildError when the written scene does not compile to exactly the
    model ``build_model`` gives (a number in the robot file with more digits than
    MJCF keeps).
    """
    folder = Path(out_dir) / robot.name
    folder.mkdir(parents=True, exist_ok=True)
    src = source if source is not None else (robot.source or "(in memory)")
    for name, text in model_files(robot, src, options).items():
        (folder / name).write_text(text)
    diff = model_differences(mujoco.MjModel.from_xml_path(str(folder / "scene.xml")),
                             committed_model(robot, options))
    if diff:
        raise _fail(src, f"the written MJCF differs from the in-memory model in {diff}",
                    f"write the robot file's numbers with at most {XML_DIGITS} significant digits")
    return folder


def committed_robot(name: str) -> tuple[Robot, str]:
    """(robot, repository-relative source path) of one of MODEL_ROBOTS."""
    return load_robot(ROBOTS_DIR / f"{name}.toml"), f"scenarios/robots/{name}.toml"


def regenerate_models(out_dir: str | Path) -> list[Path]:
    """Write ``out_dir/<robot>/`` for every robot of MODEL_ROBOTS; returns the folders."""
    folders = []
    for name in MODEL_ROBOTS:
        robot, source = committed_robot(name)
        folders.append(write_model_files(robot, out_dir, source))
    return folders

