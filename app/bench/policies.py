"""The simple dispatching rules a practitioner would try first.

Each picks one pending task per decision cycle; the runner has already dropped the tasks
that cannot be reached by their deadline.

* ``nearest``: the closest task (travel time from where the robot is now).
* ``edf``: earliest deadline first (ties: the closer one).
* ``slack``: least slack first, slack = deadline - now - travel time.
"""

from __future__ import annotations

import numpy as np

from app.bench.sim import Decision, View


class NearestPolicy:
    name = "nearest"
    drops_itself = False

    def decide(self, view: View) -> Decision:
        p = view.pending
        return Decision(int(p[int(np.argmin(view.times[p]))]))


class EdfPolicy:
    name = "edf"
    drops_itself = False

    def decide(self, view: View) -> Decision:
        p = view.pending
        order = np.lexsort((view.times[p], view.deadline[p]))
        return Decision(int(p[int(order[0])]))


class SlackPolicy:
    name = "slack"
    drops_itself = False

    def decide(self, view: View) -> Decision:
        p = view.pending
        slack = view.deadline[p] - view.now - view.times[p]
        order = np.lexsort((view.times[p], slack))
        return Decision(int(p[int(order[0])]))
