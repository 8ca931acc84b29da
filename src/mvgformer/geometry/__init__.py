"""Geometry core: cameras, projection, undistortion, triangulation, joint conventions."""

from .affine import affine_points, content_box, get_affine, transform_camera
from .calibration import FORMATS as CALIBRATION_FORMATS
from .calibration import (
    CalibrationError,
    axes_meeting_point,
    calibration_summary,
    detect_format,
    read_calibration,
    write_calibration,
)
from .camera import Camera, CameraError, select_cameras, stack_cameras
from .camera_batch import CameraBatch
from .formats.panoptic import read_panoptic_calibration, write_panoptic_calibration
from .formats.shelf_campus import read_shelf_campus_calibration, write_shelf_campus_calibration
from .joints import (
    CAMPUS14,
    COCO19,
    PANOPTIC15,
    PANOPTIC15_TO_SHELF14_PUBLISHED,
    SHELF14,
    JointConvention,
    conversion_indices,
    convert_joints,
    get_convention,
)
from .projection import distort_normalized, in_image, project_points, world_to_camera
from .rigs import CaptureSpace, Rig, available_rigs, load_calibration, load_rig
from .triangulation import triangulate
from .undistort import undistort_normalized, undistort_points

__all__ = [
    "CameraBatch",
    "affine_points",
    "content_box",
    "get_affine",
    "transform_camera",
    "CalibrationError",
    "Camera",
    "CameraError",
    "CaptureSpace",
    "Rig",
    "JointConvention",
    "PANOPTIC15",
    "COCO19",
    "SHELF14",
    "CAMPUS14",
    "PANOPTIC15_TO_SHELF14_PUBLISHED",
    "CALIBRATION_FORMATS",
    "axes_meeting_point",
    "calibration_summary",
    "detect_format",
    "read_calibration",
    "write_calibration",
    "available_rigs",
    "conversion_indices",
    "convert_joints",
    "distort_normalized",
    "get_convention",
    "in_image",
    "load_calibration",
    "load_rig",
    "project_points",
    "read_panoptic_calibration",
    "read_shelf_campus_calibration",
    "select_cameras",
    "stack_cameras",
    "triangulate",
    "undistort_normalized",
    "undistort_points",
    "world_to_camera",
    "write_panoptic_calibration",
    "write_shelf_campus_calibration",
]
