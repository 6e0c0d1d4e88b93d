"""homie's cockpit inputs as a LeRobot `Teleoperator`: found by its name
(`lerobot_teleoperator_*`); `--teleop.type=homie` makes one."""

from lerobot_teleoperator_homie.config_homie_teleop import HomieTeleopConfig
from lerobot_teleoperator_homie.homie_teleop import HomieTeleop

__all__ = ["HomieTeleop", "HomieTeleopConfig"]
