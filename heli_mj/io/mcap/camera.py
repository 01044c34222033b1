"""The rendered tag camera's images as Foxglove `CompressedImage` messages (topic
/camera/down): 8-bit gray JPEG, base64 in the JSON encoding, stamped with the time the image
was taken (`heli_mj.sensing.vision_render.RenderedTagCamera`)."""

from __future__ import annotations

import base64

import cv2
import numpy as np

from heli_mj.io.mcap.scene import stamp
from heli_mj.io.mcap.schemas import STR, TIME, _obj
from heli_mj.serde import dumps

TOPIC = "/camera/down"
FRAME = "down_camera"
JPEG_QUALITY = 90
COMPRESSED_IMAGE = _obj("foxglove.CompressedImage", {
    "timestamp": TIME, "frame_id": STR,
    "data": {"type": "string", "contentEncoding": "base64"}, "format": STR,
}, desc="A compressed image")


def rendered_camera(sim):
    """The flight's rendered camera (the perception's "vision" sensor if it keeps images), or
    None."""
    sensors = getattr(getattr(sim, "perception", None), "truth_sensors", None) or {}
    cam = sensors.get("vision")
    return cam if hasattr(cam, "last_image_t") else None


def image_message(t_ns: int, gray: np.ndarray) -> bytes:
    """One CompressedImage (JPEG) of an 8-bit image."""
    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(gray),
                           [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:  # cannot happen for an 8-bit image; never log a broken frame
        raise ValueError("JPEG encoding of the camera image failed")
    return dumps({"timestamp": stamp(t_ns), "frame_id": FRAME,
                  "data": base64.b64encode(buf.tobytes()).decode("ascii"), "format": "jpeg"})
