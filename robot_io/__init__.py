"""The robot boundary: typed messages, the backend interface, the safety gate."""

from .backend import BACKENDS as BACKENDS
from .backend import BackendError as BackendError
from .backend import RobotBackend as RobotBackend
from .backend import create_backend as create_backend
from .messages import AppliedCommand as AppliedCommand
from .messages import AudioChunk as AudioChunk
from .messages import CameraIntrinsics as CameraIntrinsics
from .messages import Command as Command
from .messages import GoTo as GoTo
from .messages import GroundTruth as GroundTruth
from .messages import LaserScan as LaserScan
from .messages import MessageError as MessageError
from .messages import Observation as Observation
from .messages import Odometry as Odometry
from .messages import PickUp as PickUp
from .messages import Pose2D as Pose2D
from .messages import PutDown as PutDown
from .messages import RgbdFrame as RgbdFrame
from .messages import Say as Say
from .messages import Stop as Stop
from .messages import SwitchDevice as SwitchDevice
from .messages import VelocityCommand as VelocityCommand
from .safety import SafetyGate as SafetyGate
from .safety import SafetyLimits as SafetyLimits
from .streams import LatestQueue as LatestQueue
from .world import FloorPlan as FloorPlan
