"""SkelNav companion: maps, skeletons, roadmaps, planning, MAVLink mission client and Zenoh bridge."""

__version__ = "0.1.0"
