"""The simulated home: the thesis testbed room, a PeopleBot-like robot, scripted people.

``SimBackend`` (registered as ``"sim"``) renders RGB-D frames and laser scans by CPU ray
casting (open3d) and carries ground truth (instance ids, classes, room, people) on every
frame. Public surface, beyond :class:`robot_io.backend.RobotBackend`:

- ``floor_plan`` (walls, areas, furniture boxes, named places), ``pose``, ``latest_odometry``
- ``objects()`` -> list of :class:`ObjectState` (id, name, class, pose, ``box``, ``on``, held)
- ``people_states()`` -> list of :class:`PersonState` (id, x, y, yaw, in_room, visible)
- ``goal_status`` / ``goal_failure`` for the last GoTo; ``spoken`` [(stamp_s, text)]
- ``pick(name_or_id)``, ``place(on=None)``; ``holding``
- ``devices()`` -> list of :class:`robot_io.world.DeviceState` (the lamp, two ceiling lights);
  ``switch(name, on)`` from the device's switch place (``SwitchDevice``), ``set_device``
  anywhere (tests); a lamp that is on lights the room in the camera
- deterministic mode (``realtime=False``): ``step(dt_s)``, ``render_rgbd()``,
  ``render_scan()``, ``odometry()``, ``set_pose(pose)``

``SimBackend`` and the state types are imported on first use, so importing ``SimConfig``
does not load open3d.
"""

from typing import TYPE_CHECKING

from .config import SimConfig as SimConfig
from .config import SimConfigError as SimConfigError

if TYPE_CHECKING:
    from .backend import SimBackend as SimBackend
    from .objects import ObjectState as ObjectState
    from .people import PersonState as PersonState


def __getattr__(name: str) -> object:
    if name == "SimBackend":
        from .backend import SimBackend

        return SimBackend
    if name == "ObjectState":
        from .objects import ObjectState

        return ObjectState
    if name == "PersonState":
        from .people import PersonState

        return PersonState
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ObjectState", "PersonState", "SimBackend", "SimConfig", "SimConfigError"]
