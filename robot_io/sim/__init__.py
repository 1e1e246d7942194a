"""The simulated home: the thesis testbed room, a PeopleBot-like robot, scripted people.

``SimBackend`` renders RGB-D frames and laser scans by CPU ray casting (open3d) and carries
ground truth (instance ids, classes, room, people) on every frame. Importing this package
imports open3d lazily only when the backend module is used.
"""

from .config import SimConfig as SimConfig
from .config import SimConfigError as SimConfigError


def __getattr__(name: str) -> object:
    if name == "SimBackend":
        from .backend import SimBackend

        return SimBackend
    if name in ("PersonState", "ObjectState"):
        from . import backend

        return getattr(backend, name)
    raise AttributeError(name)


__all__ = ["ObjectState", "PersonState", "SimBackend", "SimConfig", "SimConfigError"]
