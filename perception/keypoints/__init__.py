"""Shape Binary Patterns (SBP): 3D keypoints, binary descriptors, matching and object registration.

Thesis chapter 5 (Romero González, UCLM). See sbp.py for the pattern and the detector,
descriptor.py for the descriptor, matching.py for Hamming matching, registration.py for
model-to-scene registration.
"""

from ._cloud import CloudError as CloudError
from ._cloud import cloud_resolution as cloud_resolution
from ._cloud import finite_points as finite_points
from ._cloud import voxel_sample as voxel_sample
from .descriptor import FPFH_BYTES as FPFH_BYTES
from .descriptor import SHOT_BYTES as SHOT_BYTES
from .descriptor import DescriptorConfig as DescriptorConfig
from .descriptor import Descriptors as Descriptors
from .descriptor import compute_descriptors as compute_descriptors
from .matching import Matches as Matches
from .matching import hamming_matrix as hamming_matrix
from .matching import match_float as match_float
from .matching import match_hamming as match_hamming
from .matching import pack_bits as pack_bits
from .registration import RegistrationConfig as RegistrationConfig
from .registration import RegistrationResult as RegistrationResult
from .registration import candidate_segments as candidate_segments
from .registration import pose_error as pose_error
from .registration import register_model as register_model
from .registration import register_segmented as register_segmented
from .sbp import Keypoints as Keypoints
from .sbp import SbpConfig as SbpConfig
from .sbp import compute_patterns as compute_patterns
from .sbp import detect_keypoints as detect_keypoints
