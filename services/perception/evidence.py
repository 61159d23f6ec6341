"""Which of an image's weaker detections may add evidence to the fused map.

A fruit half behind leaves scores 0.3-0.5 in view after view, and fused over views its
confidence (1 - prod(1 - score)) passes the reporting threshold. But the detector's weaker boxes
are also its second opinions on what a confident box already shows: a box round a cluster of two
fruits (measured on world 21: 0.33 round two fruits it had boxed at 0.85 and 0.78, localised
between them with a 7 cm radius, and fused, it merged the two into one), or a fragment of one.
So a weak box adds evidence only where the confident ones leave the image unexplained: it holds
no confident box's centre, and no confident box holds its centre.
"""

from __future__ import annotations

from services.perception.detector.inference import Detection


def evidence(detections: list[Detection], confident_score: float) -> list[Detection]:
    """The confident detections, and the weaker ones no confident one explains."""
    confident = [d for d in detections if d.score >= confident_score]
    weak = [d for d in detections if d.score < confident_score]
    return confident + [w for w in weak
                        if not any(_holds(w.box, _centre(c.box)) or _holds(c.box, _centre(w.box))
                                   for c in confident)]


def _centre(box: tuple[float, float, float, float]) -> tuple[float, float]:
    return (box[0] + box[2]) / 2, (box[1] + box[3]) / 2


def _holds(box: tuple[float, float, float, float], point: tuple[float, float]) -> bool:
    return box[0] <= point[0] <= box[2] and box[1] <= point[1] <= box[3]
