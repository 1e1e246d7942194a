"""Replay backend: MCAP / rosbag2 / ROS 1 bags and RGB-D folders played as a robot.

The public surface; sources import their heavy readers only when opened.
"""

from .backend import ReplayBackend as ReplayBackend
from .config import ReplayConfig as ReplayConfig
from .config import ReplayError as ReplayError
from .sources import Item as Item
from .sources import SourceInfo as SourceInfo
from .sources import open_source as open_source
