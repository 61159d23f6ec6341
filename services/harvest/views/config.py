"""How views are chosen for the unseen canopy (the harvest service's `views` table)."""

from __future__ import annotations

from pydantic import Field

from schemas.base import Strict
from services.harvest.views.gain import Lens
from services.harvest.views.stations import ViewPlanning


class ViewConfig(Strict):
    adaptive: bool = Field(
        default=True, description="At a tree's stop, look from `first_views`, then from those "
        "of the other views that add at least `min_view_gain_voxels` (next best view); false: "
        "from every view")
    first_views: tuple[int, ...] = Field(
        default=(1, 4, 7), min_length=1, description="Looked from first at a stop (indices "
                                                     "of look_joints: each row's middle)")
    unseen_opacity: float = Field(
        default=0.5, ge=0, le=1, description="The chance an unseen voxel on a line of sight "
        "hides what lies behind it (it may be a leaf; 0: unseen space is clear)")
    min_view_gain_voxels: float = Field(
        default=8.0, ge=0, description="A view is taken while it adds at least this many "
        "expected unseen canopy voxels (at 5 cm, 8 voxels are a litre of canopy)")
    min_station_gain_voxels: float = Field(
        default=60.0, ge=0, description="A view station is driven to when its views add at "
                                        "least this many expected voxels")
    views_per_station: int = Field(default=4, ge=1, le=64)
    max_view_stations: int = Field(default=2, ge=0, le=8, description="Per tree")
    offsets_m: tuple[float, ...] = Field(
        default=(-0.6, -0.3, 0.0, 0.3, 0.6), min_length=1, max_length=32,
        description="Candidates: each of the tree's stops slid this far along the row")
    max_range_m: float = Field(default=2.5, gt=0, description="Perception's range")

    def lens(self) -> Lens:
        return Lens(max_range_m=self.max_range_m)

    def planning(self) -> ViewPlanning:
        return ViewPlanning(self.unseen_opacity, self.min_view_gain_voxels,
                            self.min_station_gain_voxels, self.views_per_station,
                            self.max_view_stations, self.offsets_m)
