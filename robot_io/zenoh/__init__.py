"""The network link: a robot agent serving its backend over Zenoh, and the console's
ZenohBackend. CDR ROS 2 payloads on zenoh-bridge-ros2dds keys (see docs/zenoh.md)."""

from .agent import AgentConfig as AgentConfig
from .agent import RobotAgent as RobotAgent
from .backend import ZenohBackend as ZenohBackend
from .keys import WireConfig as WireConfig
