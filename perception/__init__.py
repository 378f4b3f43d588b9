"""Depth sources → :class:`DepthFrame` (depth image + pinhole intrinsics + camera pose).

Modules: ``frame`` (the frame type and sensor models), ``synthetic`` (depth rendered from a
triangle mesh with seeded noise), ``filters`` (OpenCV depth filtering), ``dataset`` /
``dataset_format`` / ``dataset_writer`` / ``poses`` (the TUM-compatible dataset directory),
``realsense`` (``.bag`` recordings and live cameras through Open3D), ``teraranger`` /
``teraranger_commands`` / ``teraranger_frames`` / ``teraranger_protocol`` / ``crc`` (the
TeraRanger Evo 64px and Evo 60 m serial sensors).
"""

from outcrop.perception.frame import (
    SENSORS,
    DepthFrame,
    Intrinsics,
    SensorModel,
    radial_to_depth,
    sensor_model,
)

__all__ = ["SENSORS", "DepthFrame", "Intrinsics", "SensorModel", "radial_to_depth", "sensor_model"]
