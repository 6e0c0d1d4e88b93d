"""A homie robot as a LeRobot `Robot`: LeRobot finds this package by its name
(`lerobot_robot_*`) and `--robot.type=homie` makes one."""

from lerobot_robot_homie.config_homie_robot import HomieRobotConfig
from lerobot_robot_homie.homie_robot import HomieRobot

__all__ = ["HomieRobot", "HomieRobotConfig"]
