"""The fruit detector (issue 8): a YOLOv5n-style network in plain torch, trained from scratch
on simulator renders (by the judge's labelled data: `evaluation/detector`), served from ONNX.

- `network`: the network (CSP backbone, SPPF, PAN neck, three anchored heads) and its decoding.
- `export`: the network to ONNX, checked against torch.
- `frame`: the camera frame and the network's input, one scale apart.
- `inference`: `Detector`, what the service runs: ONNX Runtime, OpenCV NMS, no torch.

This package imports nothing itself, so the service can load `inference` without torch.
"""
