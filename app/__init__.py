"""ABBRA: the Auction Behavior-Based Robotic Architecture as a service."""

__version__ = "0.1.0"
