"""The MuJoCo world: robot description -> MjSpec / MJCF, frames, MjData readers.

The MuJoCo world is built from the robot description alone (never from analytic
results) so that the two worlds can be checked against each other.

Model layout (names in ``names.py``, frames in ``frames.py``)
------------------------------------------------------------
- ``floor``: ground plane (scene part; feet carry the contact parameters).
- one body per base, named after it, origin on the ground at x = rho_j, joints
  ``<base>_x`` (slide x), ``<base>_y`` (slide z = paper y), ``<base>_tilt`` (hinge
  on -y = paper CCW, at ground level so a force on the slide x acts like wheel
  traction: along the ground, no moment about the contacts). Mass and centre of
  gravity from the description; one sphere foot ``<base>_foot<k>`` per contact
  point, its lowest point on the contact point; a site ``<base>_exit_<exit>`` per
  exit point.
- ``platform`` body, joints ``platform_x``, ``platform_y``, ``platform_phi``,
  mass and inertia from the description, a site ``platform_<attachment>`` per
  attachment point. It touches nothing: only the cables hold it.
- one spatial tendon ``cable_<cable>`` per cable (exit site -> attachment site) and
  a pull-only motor ``tension_<cable>`` (gear -1, ctrl = tension in N, ctrlrange
  [0, tau_max]). ``tau_min`` is *not* the lower ctrl bound: a cable can go slack
  (tension 0) physically; keeping tau >= tau_min is the tension controller's job.
- the active base: a position servo ``drive_<base>`` on ``<base>_x`` (ctrl = the
  commanded rho in m, ctrlrange [rho_min, rho_max], stiffness kp = m w^2 and
  damping kv = 2 zeta m w from the base mass at ``PhysicsOptions.drive_hz``). The
  damping acts on the joint velocity, so to follow rho(t) without lag command
  ``ctrl = rho_ref + (kv / kp) * rho_dot_ref``. Force unlimited: traction limits
  are the controller's business.
- friction-held bases (``PhysicsOptions.base_hold``, the robot file's ``friction``): a passive
  base's feet are Coulomb contacts (friction mu_f) and its brake is not engaged; the active base
  rolls on frictionless feet and ``drive_<base>`` is a force motor (ctrl = drive force in N,
  ctrlrange +-drive_force_max); the simulator applies its wheels' traction limit.
- every base: a joint equality ``brake_<base>`` holding ``<base>_x`` at its rho (a
  stiff hold). Engaged from the start on passive bases; on the active base it is a
  parking brake, released at the start (``set_brake`` engages it and moves its hold
  point).
- a keyframe ``initial`` (qpos and ctrl of the initial configuration), a camera
  ``platform_track`` on the platform (follows its position) and, in the scene
  part, a camera ``overview`` (fixed, frames the whole robot over its rho range).

Joint ``ref`` values make every slide's qpos the world coordinate (rho_j, x, y) and
every hinge's qpos the paper CCW angle; ``mj_resetData`` gives the initial qpos
except a non-zero initial phi, but leaves the drive's ctrl at 0 (clamped to
rho_min): reset with the keyframe (``make_data``).

Public API: ``build_spec``, ``build_model``, ``make_data``, ``model_index`` and the
name helpers, the MjData readers (``tendon_lengths``, ``wrench_matrix``,
``cable_tensions``, ``platform_pose``, ``base_positions``, ``base_tilt``,
``foot_normal_forces``, ``foot_contact_forces``, ``base_normal_forces``, ``foot_clearance``,
``tipping_moments``), ``set_brake``, ``set_configuration``, ``validate_configuration``,
``write_model_files`` and ``regenerate_models`` (``make models`` regenerates models/).

Modules: ``build`` (MjSpec construction, ``PhysicsOptions``), ``names`` (element names,
``ModelIndex``), ``readers`` (MjData in the paper frame), ``files`` (the committed model
files), ``frames`` (paper <-> MuJoCo, the only place that converts), ``winch`` (winch-driven
elastic cables on top of a built spec: the robot file's ``cable_model = "elastic"``; the
committed models have ideal cables).

Contact and solver options (``PhysicsOptions``): see its docstring for the
measured reasons.
"""

from mcdpr_sim.mjcf.build import (BASE_HOLDS, DEFAULT_OPTIONS, MIN_MODEL_CABLE_LENGTH, ModelBuildError,
                                  PhysicsOptions, base_holds, build_model, build_spec, default_pose, make_data,
                                  set_brake, set_configuration, validate_configuration)
from mcdpr_sim.mjcf.files import (MODEL_ROBOTS, MODELS_DIR, REGENERATE, committed_robot, model_differences,
                                  model_files, regenerate_models, robot_xml, scene_xml, write_model_files)
from mcdpr_sim.mjcf.names import (CAMERAS, FLOOR_GEOM, INITIAL_KEY, PLATFORM_BODY, PLATFORM_JOINTS, ModelIndex,
                                  attachment_site_name, base_joint_names, brake_equality_name,
                                  drive_actuator_name, exit_site_name, foot_geom_name, model_index, tendon_name,
                                  tension_actuator_name)
from mcdpr_sim.mjcf.readers import (base_normal_forces, base_positions, base_tilt, cable_tensions,
                                    foot_clearance, foot_contact_forces, foot_normal_forces, platform_pose,
                                    tendon_jacobian, tendon_lengths, tipping_moments, wrench_matrix)
