"""Perception: camera model, blob detector, table plane, click + PnP initialisation, pose sources,
and the model-based edge tracker (`perception.edges`)."""

import cv2

# The images are small (320x240) and campaigns parallelise across processes: OpenCV's own
# threads cost more to start than they save here (connected components 30 us vs 70-110 us).
cv2.setNumThreads(1)
