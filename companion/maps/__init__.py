"""Occupancy grids, their file formats and the dungeon generator."""

from companion.maps.grid import OccupancyGrid

__all__ = ["OccupancyGrid"]
