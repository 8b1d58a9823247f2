"""Inspection coverage: camera model, visibility by ray casting, team coverage tracking."""

from avist_ma.coverage.camera import CameraConfig
from avist_ma.coverage.tracker import CoverageConfig, CoverageTracker, CoverageUpdate
from avist_ma.coverage.visibility import Visibility, reachable_faces

__all__ = ["CameraConfig", "CoverageConfig", "CoverageTracker", "CoverageUpdate", "Visibility", "reachable_faces"]
