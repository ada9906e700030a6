"""One router per resource: tasks, robot, world (auctions, map, time), stream, system."""
