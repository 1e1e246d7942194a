"""The simulated home as a :class:`robot_io.backend.RobotBackend`.

Two ways to run it:

- ``realtime=True`` (default): ``connect()`` starts one thread that steps the physics in
  wall-clock time and publishes Odometry, LaserScan and RgbdFrame at their rates. Stamps are
  ``time.time()`` (seconds since the epoch).
- ``realtime=False``: no thread. The caller advances time with ``step(dt_s)`` and may call
  ``render_rgbd()``, ``render_scan()`` and ``odometry()`` directly; stamps are simulated
  seconds from 0. If connected, ``step`` also publishes whatever fell due.

Do not call ``step`` yourself while the realtime thread runs.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from typing import Any

import numpy as np
import numpy.typing as npt

from ..backend import BackendError, RobotBackend
from ..messages import (
    CameraIntrinsics,
    Command,
    GoTo,
    GroundTruth,
    LaserScan,
    Odometry,
    PickUp,
    Pose2D,
    PutDown,
    RgbdFrame,
    Say,
    Stop,
    SwitchDevice,
    VelocityCommand,
)
from ..world import DeviceState, FloorPlan
from . import home, meshes
from .config import SimConfig, SimConfigError
from .meshes import TriMesh
from .navigation import Navigator
from .objects import ObjectState, SimObject, free_spot_on, initial_objects
from .people import PERSON_ID_BASE, PERSON_RADIUS_M, People, PersonState
from .planner import GridPlanner
from .render import Renderer
from .robot import (
    BaseState,
    CollisionWorld,
    base_from_camera,
    base_from_laser,
    integrate,
    world_from_base,
)

log = logging.getLogger(__name__)

_MAX_SUBSTEP_S = 0.02
_CARRY_M = (0.0, 0.0, 0.85)  # where a carried object rides, in base_link
#: a lit device's light at 1 m, as a share of full white (the room light is 0.25-0.70)
_LAMP_STRENGTH = {"lamp": 0.45, "light": 0.9}
_SWITCH_REACH_M = 0.5  # how far from a device's switch place the robot can still work the switch
_PLACE_AHEAD_M = 0.9  # objects are put down about here in front of the base, in the camera's view


class SimBackend(RobotBackend):
    """The thesis testbed home with a PeopleBot-like robot (see the package docstring)."""

    name = "sim"

    def __init__(self, config: SimConfig | None = None, **overrides: Any) -> None:
        super().__init__()
        base = config or SimConfig()
        unknown = sorted(set(overrides) - set(SimConfig.field_names()))
        if unknown:
            raise SimConfigError(
                f"unknown SimConfig option(s) {unknown}; known: {', '.join(SimConfig.field_names())}"
            )
        self.config = dataclasses.replace(base, **overrides) if overrides else base
        cfg = self.config
        self._lock = threading.RLock()
        self._plan = home.floor_plan()
        self._structure = home.structure_mesh()
        d0, d1 = home.DOOR_X_M
        walls = list(self._plan.walls)
        hallway = [((d0 - 1.0, 0.0), (d0 - 1.0, -home.HALLWAY_DEPTH_M)),
                   ((d0 - 1.0, -home.HALLWAY_DEPTH_M), (d1 + 1.0, -home.HALLWAY_DEPTH_M)),
                   ((d1 + 1.0, -home.HALLWAY_DEPTH_M), (d1 + 1.0, 0.0))]  # fmt: skip
        boxes = [b for b in self._plan.furniture if b.semantic_class != "sink"]
        boxes += home.device_footprints()
        # The robot stays in the room: its collision world closes the doorway.
        self._robot_world = CollisionWorld.build([*walls, ((d0, 0.0), (d1, 0.0))], boxes)
        self._people_world = CollisionWorld.build([*walls, *hallway], boxes)
        x0, y0, x1, y1 = self._plan.bounds_m()
        self._planner = GridPlanner(
            self._robot_world, bounds_m=(x0, y0, x1, y1), inflation_m=cfg.robot_radius_m + 0.03
        )
        self._navigator = Navigator(
            self._planner, linear_mps=cfg.goto_linear_mps, angular_radps=cfg.goto_angular_radps
        )
        self._base = BaseState(cfg.start_pose.x_m, cfg.start_pose.y_m, cfg.start_pose.yaw_rad)
        self._objects = initial_objects()
        known = {d.name for d in self._plan.devices}
        unknown_devices = sorted(set(cfg.devices_on) - known)
        if unknown_devices:
            raise SimConfigError(f"devices_on: no device {unknown_devices}; the home has {sorted(known)}")
        self._device_on = {d.name: d.name in cfg.devices_on for d in self._plan.devices}
        self._held: SimObject | None = None
        self._renderer = Renderer(
            self._static_mesh(),
            light_intensity=cfg.light_intensity,
            light_color_rgb=cfg.light_color_rgb,
            light_direction=cfg.light_direction,
        )
        self._renderer.set_lamps(self._lamps_on())
        self._people = People(
            cfg.people,
            seed=cfg.seed,
            planner=GridPlanner(
                self._people_world,
                bounds_m=(x0, y0 - home.HALLWAY_DEPTH_M, x1, y1),
                inflation_m=PERSON_RADIUS_M + 0.05,
            ),
            spots=list(home.PEOPLE_SPOTS),
            outside=((d0 + d1) / 2, -1.2),
            door=((d0 + d1) / 2, 0.0),
        )
        self._rng = np.random.default_rng([cfg.seed, 1])
        w, h = cfg.image_size
        self.intrinsics = CameraIntrinsics.from_fov(
            width=w, height=h, hfov_rad=math.radians(cfg.camera_hfov_deg)
        )
        self._base_from_camera = base_from_camera(
            forward_m=cfg.camera_forward_m,
            height_m=cfg.camera_height_m,
            pitch_down_rad=math.radians(cfg.camera_pitch_deg),
        )
        self._base_from_laser = base_from_laser(forward_m=cfg.laser_forward_m, height_m=cfg.laser_height_m)
        n_rays = round(cfg.laser_fov_deg / cfg.laser_resolution_deg) + (0 if cfg.laser_fov_deg >= 360 else 1)
        self._laser_angles = -math.radians(cfg.laser_fov_deg) / 2 + math.radians(
            cfg.laser_resolution_deg
        ) * np.arange(n_rays)
        self._time_s = 0.0
        self._next_due = {"odom": 0.0, "scan": 0.0, "rgbd": 0.0}
        self._visible_people: frozenset[int] = frozenset()
        self.spoken: list[tuple[float, str]] = []
        self.bumped = False
        self.doorbell: list[float] = []  # when visitors rang (sim stamps)
        self._connected = False
        self._thread: threading.Thread | None = None
        self._stop_event = threading.Event()
        self._latest_odometry: Odometry | None = None

    # --- RobotBackend --------------------------------------------------------------------

    def connect(self) -> None:
        with self._lock:
            if self._connected:
                return
            self._connected = True
            if self.config.realtime:
                self._stop_event.clear()
                self._thread = threading.Thread(target=self._run, name="sim-backend", daemon=True)
                self._thread.start()

    def disconnect(self) -> None:
        with self._lock:
            self._connected = False
            self._base.linear_mps = self._base.angular_radps = 0.0
            self._navigator.cancel()
            thread, self._thread = self._thread, None
        self._stop_event.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)

    @property
    def is_connected(self) -> bool:
        return self._connected

    def send(self, command: Command) -> Command:
        """Apply a command; returns it as applied (a GoTo without a path comes back as Stop)."""
        with self._lock:
            if isinstance(command, VelocityCommand):
                self._navigator.cancel()
                self._base.linear_mps, self._base.angular_radps = command.linear_mps, command.angular_radps
                return command
            if isinstance(command, Stop):
                self._navigator.cancel()
                self._base.linear_mps = self._base.angular_radps = 0.0
                return command
            if isinstance(command, GoTo):
                if not self._navigator.start(self._base, command):
                    self._base.linear_mps = self._base.angular_radps = 0.0
                    return Stop(reason=f"no path to ({command.x_m:.2f}, {command.y_m:.2f})")
                return command
            if isinstance(command, Say):
                self.spoken.append((self._stamp(), command.text))
                log.info("robot says: %s", command.text)
                return command
        # Manipulation takes the lock itself.
        if isinstance(command, PickUp):
            target: str | int = int(command.target) if command.target.isdigit() else command.target
            return (
                command if self.pick(target) else Stop(reason=f"cannot pick up {command.target!r} from here")
            )
        if isinstance(command, PutDown):
            if self.place(command.on):
                return command
            return Stop(reason=f"cannot put it down on {command.on or 'a surface'} from here")
        if isinstance(command, SwitchDevice):
            refused = self.switch(command.device, command.on)
            return command if refused is None else Stop(reason=refused)
        raise BackendError(f"the sim backend cannot execute {type(command).__name__}")

    @property
    def floor_plan(self) -> FloorPlan:
        return self._plan

    @property
    def latest_odometry(self) -> Odometry:
        return self.odometry()

    # --- state ---------------------------------------------------------------------------

    @property
    def pose(self) -> Pose2D:
        with self._lock:
            return Pose2D(x_m=self._base.x_m, y_m=self._base.y_m, yaw_rad=self._base.yaw_rad)

    @property
    def time_s(self) -> float:
        """Simulated seconds since the start."""
        return self._time_s

    @property
    def goal_status(self) -> str:
        """The last GoTo: "idle", "active", "reached", "blocked" or "unreachable"."""
        return self._navigator.status

    @property
    def goal_failure(self) -> str | None:
        """Why the last GoTo ended "blocked" or "unreachable"; None otherwise."""
        return self._navigator.reason if self._navigator.status in ("blocked", "unreachable") else None

    def set_pose(self, pose: Pose2D) -> None:
        """Teleport the base (tests, scenario setup); stops it and cancels any goal."""
        with self._lock:
            self._base = BaseState(pose.x_m, pose.y_m, pose.yaw_rad)
            self._navigator.cancel()

    def objects(self) -> list[ObjectState]:
        """Every household object (held ones included) in the world frame."""
        with self._lock:
            return [o.state() for o in self._objects]

    # --- visitors (the Welcoming-visitors scenario) ----------------------------------------

    def ring_doorbell(self, *, shirt_rgb: tuple[int, int, int], face: int | None) -> int:
        """A visitor comes to the door and waits outside it, facing in (and then the robot,
        once it is there); they walk only where :meth:`visitor_walk_to` sends them. The ring is
        kept in :attr:`doorbell` (sim stamps). Returns the visitor's person id."""
        with self._lock:
            pid = self._people.add_visitor(shirt_rgb=shirt_rgb, face=face)
            self.doorbell.append(self._stamp())
            return pid

    def visitor_walk_to(self, pid: int, x_m: float, y_m: float) -> bool:
        """Send visitor `pid` walking to (x, y); False when they cannot get there (or are gone)."""
        with self._lock:
            return self._people.send(pid, (x_m, y_m))

    def visitor_leave(self, pid: int) -> bool:
        """Visitor `pid` walks out of the door and is gone once outside."""
        with self._lock:
            return self._people.send_out(pid)

    def hand_to_robot(
        self,
        name: str,
        *,
        semantic_class: str,
        size_m: tuple[float, float, float] = (0.3, 0.22, 0.12),
        color_rgb: tuple[int, int, int] = (170, 130, 85),
    ) -> bool:
        """Someone hands the robot a new object (the postman's parcel: a cardboard box by
        default); it rides in the hand from then on, as a picked one does. False when the hand
        is full."""
        with self._lock:
            if self._held is not None:
                return False
            k = max((o.id for o in self._objects), default=0) + 1
            mesh = meshes.box((0.0, 0.0, size_m[2] / 2), size_m, color_rgb, instance_id=k)
            obj = SimObject(
                k, name, semantic_class, mesh, self._base.x_m, self._base.y_m, 0.0, 0.0, None, held=True
            )
            self._objects.append(obj)
            self._held = obj
            self._update_held()
            return True

    def visitor_state(self, pid: int) -> PersonState | None:
        """Ground truth of visitor `pid`; None once they have left."""
        return next((p for p in self.people_states() if p.id == pid), None)

    def people_states(self) -> list[PersonState]:
        """Ground truth of the scripted people; ``visible`` refers to the latest camera frame."""
        with self._lock:
            inside = [self._plan.area_at(w.x_m, w.y_m) is not None for w in self._people.walkers]
            return self._people.states(visible_ids=self._visible_people, in_room=inside)

    @property
    def holding(self) -> ObjectState | None:
        with self._lock:
            return None if self._held is None else self._held.state()

    # --- devices -------------------------------------------------------------------------

    def devices(self) -> list[DeviceState]:
        """Every device of the home and whether it is on (the ground truth)."""
        with self._lock:
            return [
                DeviceState(name=d.name, kind=d.kind, on=self._device_on[d.name], position_m=d.position_m)
                for d in self._plan.devices
            ]

    def switch(self, device: str, on: bool) -> str | None:
        """Switch `device` (its name) on or off from where the robot stands: None when done,
        else why not (no such device, or the robot is not at its switch)."""
        with self._lock:
            found = self._plan.device(device)
            if found is None:
                return f"there is no device called {device!r}"
            at = found.switch_place
            if math.hypot(at.x_m - self._base.x_m, at.y_m - self._base.y_m) > _SWITCH_REACH_M:
                return f"the switch of the {found.name} is out of reach from here"
            self.set_device(found.name, on)
            return None

    def set_device(self, name: str, on: bool) -> None:
        """Set a device's state wherever the robot is (tests, scenario setup); KeyError if
        the home has no such device."""
        with self._lock:
            if name not in self._device_on:
                raise KeyError(f"no device {name!r}; the home has {sorted(self._device_on)}")
            if self._device_on[name] != on:
                self._device_on[name] = on
                self._renderer.set_static(self._static_mesh())
                self._renderer.set_lamps(self._lamps_on())
                log.info("sim: the %s is %s", name, "on" if on else "off")

    # --- manipulation --------------------------------------------------------------------

    def _find(self, key: str | int) -> SimObject | None:
        if isinstance(key, int):
            return next((o for o in self._objects if o.id == key), None)
        k = key.strip().lower().removeprefix("the ")
        named = [o for o in self._objects if o.name.lower() == k]
        if named:
            return named[0]
        same = [o for o in self._objects if o.semantic_class.lower() == k and not o.held]
        return min(
            same, key=lambda o: math.hypot(o.x_m - self._base.x_m, o.y_m - self._base.y_m), default=None
        )

    def _reach_m(self) -> float:
        return self.config.pick_reach_m + self.config.robot_radius_m

    def pick(self, target: str | int) -> bool:
        """Grasp the object named or numbered ``target`` if it is within reach; it then rides
        on the robot. False (and nothing changes) when the hand is full or it is too far."""
        with self._lock:
            obj = self._find(target)
            if obj is None or obj.held or self._held is not None:
                return False
            if math.hypot(obj.x_m - self._base.x_m, obj.y_m - self._base.y_m) > self._reach_m():
                return False
            obj.held, obj.on, self._held = True, None, obj
            self._update_held()
            self._renderer.set_static(self._static_mesh())
            return True

    def place(self, on: str | None = None) -> bool:
        """Put the held object down on furniture ``on`` (name or class; None = the nearest
        reachable surface) at the free spot nearest to a point in front of the robot. False when nothing fits."""
        with self._lock:
            obj = self._held
            if obj is None:
                return False
            surfaces = list(home.surfaces())
            if on is not None:
                key = on.strip().lower().removeprefix("the ")
                surfaces = [s for s in surfaces if key in (s.furniture.lower(), self._class_of(s.furniture))]
            b = self._base
            ahead = (
                b.x_m + _PLACE_AHEAD_M * math.cos(b.yaw_rad),
                b.y_m + _PLACE_AHEAD_M * math.sin(b.yaw_rad),
            )
            spot = free_spot_on(
                surfaces,
                obj,
                self._objects,
                robot_xy=(b.x_m, b.y_m),
                prefer_xy=ahead,
                reach_m=self._reach_m(),
            )
            if spot is None:
                return False
            obj.on, obj.x_m, obj.y_m, obj.z_m = spot
            obj.held, self._held = False, None
            self._renderer.set_static(self._static_mesh())
            return True

    def _class_of(self, furniture: str) -> str:
        return next((b.semantic_class for b in self._plan.furniture if b.name == furniture), "")

    def _update_held(self) -> None:
        if self._held is not None:
            p = world_from_base(self._base.x_m, self._base.y_m, self._base.yaw_rad) @ np.array(
                [*_CARRY_M, 1.0]
            )
            self._held.x_m, self._held.y_m, self._held.z_m = float(p[0]), float(p[1]), float(p[2])
            self._held.yaw_rad = self._base.yaw_rad

    def _lamps_on(self) -> list[tuple[tuple[float, float, float], float]]:
        """The point lights of the devices that are on: a lamp's bulb in its shade, a ceiling
        light just under its panel."""
        out = []
        for d in self._plan.devices:
            if self._device_on[d.name]:
                x, y, z = d.position_m
                out.append(((x, y, z - 0.05), _LAMP_STRENGTH[d.kind]))
        return out

    def _static_mesh(self) -> TriMesh:
        devices = [home.device_mesh(d, self._device_on[d.name]) for d in self._plan.devices]
        return TriMesh.concat(
            [self._structure, *devices, *(o.world_mesh() for o in self._objects if not o.held)]
        )

    def _moving_meshes(self) -> list[TriMesh]:
        """People and the carried object, each a separate world-frame mesh."""
        parts = self._people.meshes()
        if self._held is not None:
            parts.append(self._held.world_mesh())
        return parts

    # --- simulation ----------------------------------------------------------------------

    def step(self, dt_s: float) -> None:
        """Advance the simulation by ``dt_s`` seconds; when connected, publish what fell due."""
        if not (math.isfinite(dt_s) and dt_s >= 0):
            raise ValueError(f"dt_s must be finite and >= 0, got {dt_s}")
        with self._lock:
            n = max(1, math.ceil(dt_s / _MAX_SUBSTEP_S))
            for _ in range(n):
                self._substep(dt_s / n)
            due = [k for k, t in self._next_due.items() if self._time_s >= t] if self._connected else []
            for k in due:
                period = 1.0 / {"odom": self.config.odom_rate_hz, "scan": self.config.laser_rate_hz,
                                "rgbd": self.config.camera_rate_hz}[k]  # fmt: skip
                nxt = self._next_due[k] + period
                self._next_due[k] = nxt if nxt > self._time_s else self._time_s + period
        for k in due:
            try:
                obs = (
                    self.odometry()
                    if k == "odom"
                    else self.render_scan()
                    if k == "scan"
                    else self.render_rgbd()
                )
                self._publish(obs)
            except Exception:  # a failed render drops a frame, never the loop
                log.exception("sim: producing %s failed", k)

    def _substep(self, dt: float) -> None:
        others = self._people.discs()
        self._navigator.control(self._base, dt, others, self.config.robot_radius_m)
        hit = integrate(self._base, dt, self._robot_world, self.config.robot_radius_m, others)
        if hit is not None:
            self.bumped = True
            if hit == "static":  # a person in the way only makes GoTo wait
                self._navigator.bumped()
        self._update_held()
        self._people.step(dt, (self._base.x_m, self._base.y_m), self.config.robot_radius_m)
        self._time_s += dt

    def _run(self) -> None:
        period = 1.0 / self.config.odom_rate_hz
        last = time.monotonic()
        while not self._stop_event.is_set():
            now = time.monotonic()
            try:
                self.step(min(now - last, 0.25))
            except Exception:
                log.exception("sim: step failed")
            last = now
            self._stop_event.wait(max(period - (time.monotonic() - now), 0.001))

    def _stamp(self) -> float:
        return time.time() if self.config.realtime else self._time_s

    # --- sensors -------------------------------------------------------------------------

    def world_from_camera(self) -> npt.NDArray[np.float64]:
        """The optical camera frame in the world frame now (4x4)."""
        p = self.pose
        return world_from_base(p.x_m, p.y_m, p.yaw_rad) @ self._base_from_camera

    def odometry(self) -> Odometry:
        """The base's pose (exact, no drift) and commanded body velocity now."""
        with self._lock:
            b = self._base
            odom = Odometry(
                stamp_s=self._stamp(),
                pose=Pose2D(x_m=b.x_m, y_m=b.y_m, yaw_rad=b.yaw_rad),
                linear_mps=b.linear_mps,
                angular_radps=b.angular_radps,
            )
            self._latest_odometry = odom
            return odom

    def render_scan(self) -> LaserScan:
        """A 2D laser scan at the current pose: ranges outside [min, max] are inf."""
        cfg = self.config
        with self._lock:
            p = self.pose
            world_from_laser = world_from_base(p.x_m, p.y_m, p.yaw_rad) @ self._base_from_laser
            moving = self._moving_meshes()
            stamp = self._stamp()
        ranges = self._renderer.cast_planar(world_from_laser[:3, 3], self._laser_angles + p.yaw_rad, moving)
        ranges[(ranges < cfg.laser_range_min_m) | (ranges > cfg.laser_range_max_m)] = np.inf
        return LaserScan(
            stamp_s=stamp,
            ranges_m=ranges.astype(np.float32),
            angle_min_rad=float(self._laser_angles[0]),
            angle_increment_rad=math.radians(cfg.laser_resolution_deg),
            range_min_m=cfg.laser_range_min_m,
            range_max_m=cfg.laser_range_max_m,
            world_from_laser=world_from_laser,
        )

    def render_rgbd(self) -> RgbdFrame:
        """An RGB-D frame at the current pose with ground truth; depth 0.0 = no return."""
        cfg = self.config
        with self._lock:
            world_from_camera = self.world_from_camera()
            moving = self._moving_meshes()
            stamp = self._stamp()
            room = self._plan.area_at(self._base.x_m, self._base.y_m) or "outside"
            classes = {o.id: o.semantic_class for o in self._objects}
            classes.update({w.id: "person" for w in self._people.walkers})
        res = self._renderer.render(self.intrinsics, world_from_camera, moving)
        depth = res.depth_m.copy()
        if cfg.depth_noise_m > 0:
            finite = np.isfinite(depth)
            noise = self._rng.standard_normal(int(finite.sum())).astype(np.float32)
            depth[finite] += noise * np.float32(cfg.depth_noise_m) * depth[finite] ** 2
        depth[~((depth >= cfg.depth_min_m) & (depth <= cfg.depth_max_m))] = 0.0
        ids = res.instance_ids
        person_px = ids[ids > PERSON_ID_BASE]
        people = tuple(int(i) for i in np.unique(person_px)) if person_px.size else ()
        with self._lock:
            self._visible_people = frozenset(people)
        return RgbdFrame(
            stamp_s=stamp,
            rgb=res.rgb,
            depth_m=depth.astype(np.float32, copy=False),
            intrinsics=self.intrinsics,
            world_from_camera=world_from_camera,
            ground_truth=GroundTruth(
                instance_ids=ids, instance_classes=classes, room=room, people_ids=people
            ),
        )
