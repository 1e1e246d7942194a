"""Object recognition for the semantic map: models (EfficientNet-Lite0 converted without
torch, YOLOv3-tiny via OpenCV DNN, plug-in ONNX models), the lexical -> semantic class table,
and four segmentation methods that turn RGB-D frames into 3D object hypotheses.

Heavy dependencies (onnx, onnxruntime, cv2, open3d) are imported by the modules that use them.
"""

from .labels import SemanticTable as SemanticTable
from .labels import coco_names as coco_names
from .labels import imagenet_labels as imagenet_labels
from .types import Detection2D as Detection2D
from .types import ObjectHypothesis as ObjectHypothesis
