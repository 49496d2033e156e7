"""Features (paper 000 III-B.4): s, s* and J for each kind of task, one per file."""

from .base import Feature, FeatureValue
from .com import ComFeature
from .joint_limits import JointLimitsFeature
from .pose import PoseFeature
from .posture import PostureFeature
from .relative_pose import RelativePoseFeature
from .vector import VectorFeature
from .waist import WaistFeature

__all__ = ["Feature", "FeatureValue", "ComFeature", "JointLimitsFeature", "PoseFeature", "PostureFeature",
           "RelativePoseFeature", "VectorFeature", "WaistFeature"]
