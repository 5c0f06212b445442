"""The robot description (the bottom layer, used by everything above): frozen dataclasses,
the TOML loader with its errors, and the robots shipped with the package."""

from mcdpr_sim.robot.description import (ROLES, Base, Cable, Platform, Robot, RobotArrays, RobotFileError,
                                         default_robot, load_robot, resolve_robot, robot_from_dict,
                                         shipped_robot_names)
from mcdpr_sim.robot.errors import InputError
from mcdpr_sim.robot.shipped import MODELS_DIR, ROBOTS_DIR, TASKS_DIR, shipped_dir
