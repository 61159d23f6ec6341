"""What perception says it saw: the fruit service's query and reply, and what a recording shows
of it in Foxglove (detections over the image, fruits in the 3D scene).

Positions are perception's estimates, never ground truth: `base_link` at the image's time and
`map` through the robot's own pose estimate.
"""

from __future__ import annotations

from typing import Self

from pydantic import Field, model_validator

from schemas.base import Message, Strict, Time
from schemas.geometry import Pose, Vector3

MAX_FRUITS_PER_REPLY = 1000


class FruitQuery(Strict):
    """Capture from where the camera is now, detect, localise, and reply with the fruits."""

    forget: bool = Field(default=False,
                         description="Drop what earlier queries saw first (a new tree or stop)")
    min_confidence: float = Field(default=0.0, ge=0, le=1,
                                  description="Leave out fused fruits less sure than this")
    defer: bool = Field(default=False,
                        description="Reply once the image is taken (pending, no fruits), and "
                                    "detect and fuse it after the reply: the asker moves on to "
                                    "its next view meanwhile; every later query's reply "
                                    "includes it")
    capture: bool = Field(default=True,
                          description="False: take no image; reply with the fruits fused so "
                                      "far (the end of a run of deferred queries)")

    @model_validator(mode="after")
    def _takes_an_image(self) -> Self:
        if not self.capture and (self.forget or self.defer):
            raise ValueError("forget and defer need an image: not with capture false")
        return self


class Box(Strict):
    """A detection's box in image pixels (edges: x0, y0 top-left; x1, y1 bottom-right)."""

    x0: float
    y0: float
    x1: float
    y1: float
    score: float = Field(ge=0, le=1)


class LocateQuery(Strict):
    """One new image from where the camera is now: every fruit detected in it, localised on its
    own and not fused with earlier views (the pick's close look before it reaches in)."""

    min_score: float | None = Field(
        default=None, gt=0, lt=1, description="Detections at least this sure (default: the "
        "service's threshold); an asker who knows where to look may accept less")


class LocatedFruit(Strict):
    position_map: Vector3 | None = Field(description="Centre in map, from this image alone; "
                                         "none where its depth shows no whole fruit (a leaf "
                                         "in front): then only its bearing is known")
    bearing_map: Vector3 = Field(description="Unit ray from the camera through the box's "
                                             "centre, in map")
    radius_m: float | None = Field(default=None, gt=0)
    sigma_m: float | None = Field(default=None, ge=0,
                                  description="1-sigma uncertainty of the centre (depth noise)")
    box: Box


class LocateReply(Message):
    image_stamp: Time = Field(description="Header stamp of the image taken")
    sim_time: float = Field(description="The image's simulated time")
    camera_map: Vector3 = Field(description="The camera's optical centre in map")
    fruits: list[LocatedFruit] = Field(max_length=MAX_FRUITS_PER_REPLY,
                                       description="Every box the detector found, best first")
    detect_ms: float = Field(ge=0)


class PerceivedFruit(Strict):
    id: str = Field(description="Stable across queries while perception keeps it in memory")
    position_base: Vector3 = Field(description="Centre in base_link, at the latest image's time")
    position_map: Vector3 = Field(description="Centre in map")
    radius_m: float = Field(gt=0)
    confidence: float = Field(ge=0, le=1, description="1 - prod(1 - score) over its views")
    views: int = Field(ge=1, description="Images it was seen in")
    box: Box | None = Field(default=None, description="Its box in the latest image, if seen there")
    image_stamp: Time = Field(description="Header stamp of the latest image that saw it")


class FruitList(Message):
    image_stamp: Time = Field(description="Header stamp of the image this query captured")
    sim_time: float = Field(description="The image's simulated time")
    detections: int = Field(ge=0, description="Boxes the detector found in this image")
    fruits: list[PerceivedFruit] = Field(max_length=MAX_FRUITS_PER_REPLY)
    detect_ms: float = Field(ge=0)
    total_ms: float = Field(ge=0, description="Capture to reply, wall time")
    pending: bool = Field(default=False,
                          description="A deferred query's reply: the image was taken and will "
                                      "be fused before the next query is answered; no fruits")


# --- Foxglove's well-known schemas, field for field (JSON encoding), plus our header
class Color(Strict):
    r: float = Field(ge=0, le=1)
    g: float = Field(ge=0, le=1)
    b: float = Field(ge=0, le=1)
    a: float = Field(ge=0, le=1)


class Point2(Strict):
    x: float
    y: float


class PointsAnnotation(Strict):
    timestamp: Time
    type: int = Field(ge=0, le=4, description="2: LINE_LOOP (a closed polygon)")
    points: list[Point2]
    outline_color: Color
    outline_colors: list[Color] = []
    fill_color: Color
    thickness: float = Field(ge=0)


class TextAnnotation(Strict):
    timestamp: Time
    position: Point2
    text: str
    font_size: float = Field(gt=0)
    text_color: Color
    background_color: Color


class ImageAnnotations(Message):
    """foxglove.ImageAnnotations: drawn over the camera image of the same timestamp."""

    circles: list[dict] = []
    points: list[PointsAnnotation]
    texts: list[TextAnnotation]


class Duration(Strict):
    sec: int = Field(ge=0)
    nsec: int = Field(ge=0, lt=1_000_000_000)


class SpherePrimitive(Strict):
    pose: Pose
    size: Vector3
    color: Color


class CubePrimitive(Strict):
    pose: Pose
    size: Vector3
    color: Color


class CylinderPrimitive(Strict):
    pose: Pose
    size: Vector3 = Field(description="x, y: diameters; z: height (along the pose's z)")
    bottom_scale: float = 1.0
    top_scale: float = 1.0
    color: Color


class TextPrimitive(Strict):
    pose: Pose
    billboard: bool = True
    font_size: float = Field(gt=0)
    scale_invariant: bool = True
    color: Color
    text: str


class LinePrimitive(Strict):
    type: int = Field(default=0, ge=0, le=2,
                      description="0: LINE_STRIP, 1: LINE_LOOP, 2: LINE_LIST")
    pose: Pose
    thickness: float = Field(gt=0)
    scale_invariant: bool = True
    points: list[Vector3]
    color: Color


class SceneEntity(Strict):
    timestamp: Time
    frame_id: str
    id: str
    lifetime: Duration = Duration(sec=0, nsec=0)
    frame_locked: bool = False
    spheres: list[SpherePrimitive] = []
    cubes: list[CubePrimitive] = []
    cylinders: list[CylinderPrimitive] = []
    lines: list[LinePrimitive] = []
    texts: list[TextPrimitive] = []


class SceneEntityDeletion(Strict):
    timestamp: Time
    type: int = Field(ge=0, le=1, description="1: ALL")
    id: str = ""


class SceneUpdate(Message):
    """foxglove.SceneUpdate: 3D markers (perception's fruits; the harvest's arm paths and
    outcomes)."""

    deletions: list[SceneEntityDeletion] = []
    entities: list[SceneEntity]
