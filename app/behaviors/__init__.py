"""The behavior library (paper section 4.1): goals and behaviors for the five task kinds.

``Library`` is the entry point: it validates requests, builds their goals, and makes the
per-cycle :class:`Snapshot` every behavior bids from. The behaviors live in one module per
resource: ``drive`` (goto, safe-avoid), ``seek`` (search and centre: find and unknown visits,
with the camera child), ``gripper`` (pick and drop); ``navigation`` holds the geometry
(per-goal distance fields, path pursuit, Bug2-style wall following without a map).

How the metrics are designed, so the paper's effects come out of eqs. 5-7 alone:

* every task bid on the drive carries **one** spatial metric, ``distance`` (true path length
  with a map, Euclidean without): nearest goal first;
* an unseen ``find`` bids only its deadline when it has one (the temporal term alone wins the
  base: the robot wanders, Test 2.3), else ``blob_size`` 0 and only when no goal with a known
  target waits (the robot searches once nothing else is left);
* a seen object is a location bid by ``distance``; within 4 m (tracked) its ``blob_size``
  joins the bid, the only drive bid that carries one, so a green close by wins the base
  opportunistically (Tests 1.3, 2.1) while an escalated or urgent deadline still beats it;
* the time left a behavior bids is its estimate plus an equal reserve; a critical
  "finish by" goto whose slack drops below its estimate turns *urgent* and bids its deadline
  alone (level >= 1), so a tight deadline beats proximity with time to spare; the drop policy
  judges the plain estimate, so an infeasible critical task is missed at once (Test 3.2);
* safe-avoid bids ``proximity`` only when an obstacle is close ahead; grip and release bid the
  ``gripper`` state only when their action would change it (empty and in reach; holding and
  at the place), so pick and drop never undo each other.
"""

from app.behaviors.drive import ARRIVE_M, TIME_RESERVE, GotoBehavior, Navigator, SafeAvoid
from app.behaviors.gripper import Grip, Release
from app.behaviors.library import RESOURCES, Library
from app.behaviors.navigation import DistanceOracle
from app.behaviors.seek import CenterCamera, Explorer, SeekDrive
from app.behaviors.snapshot import Sighting, Snapshot

__all__ = [
    "ARRIVE_M",
    "RESOURCES",
    "TIME_RESERVE",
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
