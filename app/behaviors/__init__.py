"""The behavior library (paper section 4.1): goals and behaviors for the five task kinds.

``Library`` is the entry point: it validates requests, builds their goals, and makes the
per-cycle :class:`Snapshot` every behavior bids from. The behaviors themselves live in one
module per resource: ``drive`` (goto, safe-avoid), ``seek`` (search and centre: find and
unknown visits, with the camera child), ``gripper`` (pick and drop); ``navigation`` holds the
geometry (distance fields, path pursuit, reactive avoidance).
"""

from app.behaviors.drive import ARRIVE_M, GotoBehavior, Navigator, SafeAvoid
from app.behaviors.gripper import Grip, Release
from app.behaviors.library import RESOURCES, Library
from app.behaviors.navigation import DistanceOracle
from app.behaviors.seek import CenterCamera, Explorer, SeekDrive
from app.behaviors.snapshot import Sighting, Snapshot

__all__ = [
    "ARRIVE_M",
    "RESOURCES",
    "CenterCamera",
    "DistanceOracle",
    "Explorer",
    "GotoBehavior",
    "Grip",
    "Library",
    "Navigator",
    "Release",
    "SafeAvoid",
    "SeekDrive",
    "Sighting",
    "Snapshot",
]
