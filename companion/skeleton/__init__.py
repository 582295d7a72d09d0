"""Skeletonizers: every one maps a free-space mask to a skeleton mask that lies inside it."""

from companion.skeleton.base import Skeletonizer, get_skeletonizer, skeletonizer_names
from companion.skeleton.classic import MedialAxisSkeletonizer, ZhangSuenSkeletonizer
from companion.skeleton.skelunet import SkelUnetSkeletonizer  # noqa: F401  (registers "skelunet")

__all__ = [
    "Skeletonizer",
    "ZhangSuenSkeletonizer",
    "MedialAxisSkeletonizer",
    "get_skeletonizer",
    "skeletonizer_names",
]
