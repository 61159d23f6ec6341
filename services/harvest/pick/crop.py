"""The pick's collision scenes at one stop: the surveyed wood and boxes, and the fruits that
perception reported there, less those already in the bin.

Each pick plans in a scene without its own fruit (the jaws must close around it) but with every
other fruit still hanging, so an approach goes round a neighbour instead of knocking it off.
A scene costs about a millisecond to build and is built when asked.
"""

from __future__ import annotations

from collections.abc import Sequence

from services.harvest.pick.scene import Ball, PlanningScene, SceneObstacle


class CropScenes:
    def __init__(self, fixed: Sequence[SceneObstacle], fruits: dict[str, Ball]) -> None:
        self._fixed, self._fruits = tuple(fixed), dict(fruits)

    def picking(self, fruit_id: str) -> PlanningScene:
        """The scene for the pick of `fruit_id`: every other fruit still on the tree."""
        return PlanningScene([*self._fixed, *(ball for other, ball in self._fruits.items()
                                              if other != fruit_id)])

    def hanging(self) -> PlanningScene:
        """The scene with every fruit still on the tree (to move the arm between picks)."""
        return PlanningScene([*self._fixed, *self._fruits.values()])

    def harvested(self, fruit_id: str) -> None:
        """`fruit_id` is in the bin: no longer in anyone's way."""
        self._fruits.pop(fruit_id, None)
