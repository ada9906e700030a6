"""ABBRA-plus: the paper's auction with look-ahead penalties and a reference plan (pure).

A bidding rule the arbiter takes on a mutex (``Mutex.rule``, the
:class:`~app.arbiter.decision.Rule` protocol) and a planner: :mod:`app.plus.levels` holds
the equations (the paper's level minus whole penalty counts), :mod:`app.plus.plan` the
reference plan (insertion, rollouts of the auction) and :func:`~app.plus.plan.predict_schedule`
(a robot's auction rolled forward, for a fleet), :mod:`app.plus.rule` the mutex's rule
(:class:`~app.plus.rule.PlusRule`; importing it registers ``"plus"`` with
:data:`app.arbiter.decision.RULES`, so recorded plus rounds replay).
"""

from app.plus.levels import PlusConfig
from app.plus.plan import Schedule, predict_schedule
from app.plus.rule import PlusRule, install, lookahead_from

__all__ = ["PlusConfig", "PlusRule", "Schedule", "install", "lookahead_from", "predict_schedule"]
