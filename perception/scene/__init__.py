"""Indoor scene (room) classification: BoVW + spatial pyramids on colour and depth images,
3D spatial pyramids and global 3D descriptors on point clouds, descriptor combination
(DLC/CLC) and calibrated classifiers (thesis chapter 3).

Typical use::

    from perception.scene import SceneModel, default_model_path
    model = SceneModel.load(default_model_path())
    prediction = model.predict(rgbd_frame)  # .label, .probabilities {class: p}

Heavy modules (OpenCV, open3d, scikit-learn, onnxruntime) are imported where they are used.
"""

from .dataset import SceneDataError as SceneDataError
from .dataset import SceneDataset as SceneDataset
from .dataset import load_dataset as load_dataset
from .descriptors import DescriptorError as DescriptorError
from .descriptors import DescriptorSpec as DescriptorSpec
from .model import ModelFileError as ModelFileError
from .model import Prediction as Prediction
from .model import SceneModel as SceneModel
from .model import evaluate_model as evaluate_model
from .model import train_model as train_model
from .shipped import default_model_path as default_model_path

__all__ = [
    "DescriptorError", "DescriptorSpec", "ModelFileError", "Prediction", "SceneDataError", "SceneDataset",
    "SceneModel", "default_model_path", "evaluate_model", "load_dataset", "train_model",
]  # fmt: skip
