"""Occupancy grids, their file formats and the dungeon generator."""

from companion.maps.grid import OccupancyGrid
from companion.maps.image import load_image, save_image
from companion.maps.io import load_map
from companion.maps.movingai import MovingAIScenario, load_movingai_map, load_scenarios
from companion.maps.npy import load_npy
from companion.maps.resample import resample
from companion.maps.ros import RosMapInfo, load_ros_map, load_ros_occupancy, save_ros_map

__all__ = [
    "OccupancyGrid",
    "load_map",
    "load_image",
    "save_image",
    "load_ros_map",
    "load_ros_occupancy",
    "save_ros_map",
    "RosMapInfo",
    "load_movingai_map",
    "load_scenarios",
    "MovingAIScenario",
    "load_npy",
    "resample",
]
