"""The fleet: many robots, one service, over NATS JetStream.

Each robot runs an *agent* (:mod:`app.fleet.agent`): its own control loop and arbiter behind
a :class:`~app.fleet.port.RobotPort`, plus its side of the protocol. The *fleet service*
(:mod:`app.fleet.service`, API in :mod:`app.fleet.api`) keeps every task and auctions each
one across the live robots over NATS (:mod:`app.fleet.auction`); the allocation itself
(predicted schedules, bids, the award, re-auction) is :mod:`app.fleet.allocation`, pure, on
the route arithmetic of :mod:`app.fleet.routes`. Messages are in :mod:`app.fleet.schemas`,
subjects in :mod:`app.fleet.subjects`; :mod:`app.fleet.natsserver` starts a private
nats-server.
"""
