"""linktrack: the pose of every link of a multi-link arm from one moving camera.

The C++ core (``linktrack._core``) holds the data model, the Vulkan template
engine and the tracker; this package re-exports it and adds the scripting
layer (evaluation, synthetic sequences, the command line).

Shapes: poses are ``(4, 4)`` float64 arrays ``T_a_b`` (maps frame-b points into
frame a); several poses are ``(n, 4, 4)``. Images are ``(H, W, 3)`` uint8 RGB.
"""
from ._core import (  # noqa: F401
    Arm,
    Camera,
    DeviceError,
    Error,
    Joint,
    Light,
    Link,
    Material,
    Mesh,
    Renderer,
    Pivot,
    Sequence,
    TemplateEngine,
    Tracker,
    default_tracker_config,
    check_tracker_config,
    tracker_config_keys,
    read_tracking_output,
    read_tum,
    viewpoint_hypotheses,
    vulkan_devices,
    vulkan_selftest,
    write_tum,
)
from ._core import EdgeExtractor, align_chain, fill_topology, joint_bends_deg, joint_gaps, opencv_edge_reference, refine_arm  # noqa: F401

__version__ = "0.1.0"

# The scripting layer on top of the core.
from .armgen import make_snake_arm  # noqa: E402,F401
from .evaluation import evaluate, evaluate_baseline  # noqa: E402,F401
from .tracking import track_sequence  # noqa: E402,F401
