"""homie-video: camera frames as JPEG on `homie/<robot>/video/<camera>`.

A `CameraSource` (test pattern, simulator camera, V4L2, RealSense) gives BGR frames; the
service encodes the latest one at a fixed rate and publishes it; `VideoReceiver` is the
consumer side. Every part skips frames rather than queue them: old video is worthless.
"""
