"""People perception: detection from laser, depth and colour, fusion, tracking, faces.

The console's entry point::

    pipeline = PeoplePipeline.default(faces=FacePipeline(FaceRecognizer(store.embeddings())))
    tracks = pipeline.step(stamp_s, scan=scan, frame=frame)   # list[Track], world frame

which is, per time step: ``LegDetector.load()`` (shipped model, SHA-256 checked),
``DepthPeopleDetector()``, ``ColourPeopleDetector()`` (HOG; any BoxDetector plugs in),
``fuse_detections(...)``, ``PeopleTracker.update(...)``, faces attached to the nearest track.

Faces (optional dlib): ``FacePipeline(FaceRecognizer(FaceStore(path).embeddings()))``.
Heavy modules (faces, training, bag reading) are imported on use, not here.
"""

from .colour import BoxDetector as BoxDetector
from .colour import ColourPeopleDetector as ColourPeopleDetector
from .colour import HogPeopleDetector as HogPeopleDetector
from .colour import ImageBox as ImageBox
from .colour import YoloPersonBoxes as YoloPersonBoxes
from .colour import box_to_person as box_to_person
from .depth import DepthDetectorConfig as DepthDetectorConfig
from .depth import DepthPeopleDetector as DepthPeopleDetector
from .fusion import fuse_detections as fuse_detections
from .laser_clusters import FEATURE_NAMES as FEATURE_NAMES
from .laser_clusters import segment_scan as segment_scan
from .laser_legs import LegDetector as LegDetector
from .laser_legs import LegDetectorConfig as LegDetectorConfig
from .laser_legs import pair_legs as pair_legs
from .mot import MotAccumulator as MotAccumulator
from .mot import MotSummary as MotSummary
from .pipeline import PeoplePipeline as PeoplePipeline
from .pipeline import PipelineConfig as PipelineConfig
from .tracking import PeopleTracker as PeopleTracker
from .tracking import TrackerConfig as TrackerConfig
from .types import Identity as Identity
from .types import LegDetection as LegDetection
from .types import PeopleInputError as PeopleInputError
from .types import PersonDetection as PersonDetection
from .types import Track as Track
