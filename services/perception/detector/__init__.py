"""The fruit detector (issue 8): a YOLOv5n-style network in plain torch, trained here from
scratch on simulator renders, served from ONNX.

- `network`: the network (CSP backbone, SPPF, PAN neck, three anchored heads) and its decoding.
- `loss`: YOLOv5's target assignment, CIoU box loss, BCE objectness and class losses.
- `augment`: mosaic, scale/translate, HSV jitter, flips, seeded.
- `data`: a YOLO-format dataset directory, and batches.
- `train`: `train(dataset_dir, out_dir, config)`, the run that makes the shipped model.
- `export`: the network to ONNX, checked against torch.
- `evaluate`: COCO mAP by faster-coco-eval.
- `frame`: the camera frame and the network's input, one scale apart.
- `inference`: `Detector`, what the service runs: ONNX Runtime, OpenCV NMS, no torch.

This package imports nothing itself, so the service can load `inference` without torch.
"""
