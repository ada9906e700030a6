"""The fleet: many robots, one service. :mod:`app.fleet.allocation` is the cross-robot
auction (pure); :mod:`app.fleet.routes` the route arithmetic under it."""
