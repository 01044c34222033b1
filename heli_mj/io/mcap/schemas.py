"""Foxglove's JSON schemas (foxglove.FrameTransform, foxglove.SceneUpdate, foxglove.Log), written
out as dicts after the published schemas (github.com/foxglove/foxglove-sdk, schemas/jsonschema),
and heli_mj's own topic schemas. Foxglove picks panels by schema name; the JSON schema text
feeds message-path completion in plots."""

from __future__ import annotations

NUM = {"type": "number"}
BOOL = {"type": "boolean"}
STR = {"type": "string"}


def _obj(title: str | None, props: dict, required: bool = True, desc: str = "") -> dict:
    o: dict = {"type": "object", "properties": props}
    if title:
        o["title"] = title
    if desc:
        o["description"] = desc
    if required:
        o["required"] = list(props)
    return o


def _enum(title: str, names: list[str]) -> dict:
    return {"title": title, "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


def _arr(items: dict) -> dict:
    return {"type": "array", "items": items}


TIME = {
    "type": "object", "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
DURATION = {
    "type": "object", "title": "duration",
    "properties": {
        "sec": {"type": "integer"},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}
VECTOR3 = _obj("foxglove.Vector3", {"x": NUM, "y": NUM, "z": NUM})
POINT3 = _obj("foxglove.Point3", {"x": NUM, "y": NUM, "z": NUM})
QUATERNION = _obj("foxglove.Quaternion", {"x": NUM, "y": NUM, "z": NUM, "w": NUM})
POSE = _obj("foxglove.Pose", {"position": VECTOR3, "orientation": QUATERNION})
COLOR = _obj("foxglove.Color", {"r": NUM, "g": NUM, "b": NUM, "a": NUM})
KEY_VALUE = _obj("foxglove.KeyValuePair", {"key": STR, "value": STR})

CUBE = _obj("foxglove.CubePrimitive", {"pose": POSE, "size": VECTOR3, "color": COLOR})
SPHERE = _obj("foxglove.SpherePrimitive", {"pose": POSE, "size": VECTOR3, "color": COLOR})
CYLINDER = _obj("foxglove.CylinderPrimitive", {
    "pose": POSE, "size": VECTOR3, "bottom_scale": NUM, "top_scale": NUM, "color": COLOR,
})
LINE_TYPES = ["LINE_STRIP", "LINE_LOOP", "LINE_LIST"]
LINE = _obj("foxglove.LinePrimitive", {
    "type": _enum("foxglove.LineType", LINE_TYPES),
    "pose": POSE, "thickness": NUM, "scale_invariant": BOOL, "points": _arr(POINT3),
    "color": COLOR, "colors": _arr(COLOR),
    "indices": _arr({"type": "integer", "minimum": 0}),
})
ARROW = _obj("foxglove.ArrowPrimitive", {
    "pose": POSE, "shaft_length": NUM, "shaft_diameter": NUM, "head_length": NUM,
    "head_diameter": NUM, "color": COLOR,
})
TEXT = _obj("foxglove.TextPrimitive", {
    "pose": POSE, "billboard": BOOL, "font_size": NUM, "scale_invariant": BOOL,
    "color": COLOR, "text": STR,
})
TRIANGLES = _obj("foxglove.TriangleListPrimitive", {
    "pose": POSE, "points": _arr(POINT3), "color": COLOR, "colors": _arr(COLOR),
    "indices": _arr({"type": "integer", "minimum": 0}),
})
MODEL = _obj("foxglove.ModelPrimitive", {
    "pose": POSE, "scale": VECTOR3, "color": COLOR, "override_color": BOOL, "url": STR,
    "media_type": STR, "data": {"type": "string", "contentEncoding": "base64"},
})
SCENE_ENTITY = _obj("foxglove.SceneEntity", {
    "timestamp": TIME, "frame_id": STR, "id": STR, "lifetime": DURATION, "frame_locked": BOOL,
    "metadata": _arr(KEY_VALUE), "arrows": _arr(ARROW), "cubes": _arr(CUBE),
    "spheres": _arr(SPHERE), "cylinders": _arr(CYLINDER), "lines": _arr(LINE),
    "triangles": _arr(TRIANGLES), "texts": _arr(TEXT), "models": _arr(MODEL),
})
SCENE_ENTITY_DELETION = _obj("foxglove.SceneEntityDeletion", {
    "timestamp": TIME, "type": _enum("foxglove.SceneEntityDeletionType", ["MATCHING_ID", "ALL"]),
    "id": STR,
})

FRAME_TRANSFORM = _obj("foxglove.FrameTransform", {
    "timestamp": TIME, "parent_frame_id": STR, "child_frame_id": STR,
    "translation": VECTOR3, "rotation": QUATERNION,
}, desc="A transform between two reference frames in 3D space")
SCENE_UPDATE = _obj("foxglove.SceneUpdate", {
    "deletions": _arr(SCENE_ENTITY_DELETION), "entities": _arr(SCENE_ENTITY),
}, desc="An update to the entities displayed in a 3D scene")
LOG_LEVELS = ["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"]
LOG = _obj("foxglove.Log", {
    "timestamp": TIME, "level": _enum("foxglove.LogLevel", LOG_LEVELS), "message": STR,
    "name": STR, "file": STR, "line": {"type": "integer", "minimum": 0},
}, desc="A log message")

# -- heli_mj topics (thesis frames: NED world, FRD body, Euler ZYX; SI units, angles in rad) --


def _num(desc: str) -> dict:
    return {"type": "number", "description": desc}


def _ned(desc: str, unit: str) -> dict:
    return _obj(None, {k: _num(f"{k.upper()} ({unit})") for k in ("n", "e", "d")}, desc=desc)


EULER = _obj(None, {"phi": _num("roll (rad)"), "theta": _num("pitch (rad)"),
                    "psi": _num("yaw (rad)")}, desc="Euler ZYX angles, R = R_psi R_theta R_phi")
RATES = _obj(None, {"p": _num("roll rate (rad/s)"), "q": _num("pitch rate (rad/s)"),
                    "r": _num("yaw rate (rad/s)")}, desc="body rates, FRD")
EULER_RATE = _obj(None, {k: _num(f"d{k}/dt (rad/s)") for k in ("phi", "theta", "psi")})

STATE = _obj("heli_mj.State", {
    "t": _num("simulated time (s)"),
    "s": _ned("position of the centre of gravity, NED", "m"),
    "v": _ned("velocity, NED", "m/s"),
    "euler": EULER, "omega": RATES,
    "height_above_deck": _num("lowest skid point above the deck plane, along its normal (m)"),
    "wind": _ned("wind velocity, NED", "m/s"),
    "phase": STR,
}, desc="The thesis's 12-state x = (s, v, Theta, omega) and the deck-relative height")
REFERENCE = _obj("heli_mj.Reference", {
    "t": _num("simulated time (s)"),
    "s": _ned("reference position, NED", "m"),
    "v": _ned("reference velocity, NED", "m/s"),
    "a": _ned("reference acceleration, NED", "m/s^2"),
    "euler": EULER, "omega": RATES,
}, required=False, desc="What the translational loop is asked to follow")
CONTROL = _obj("heli_mj.Control", {
    "t": _num("simulated time (s)"),
    "a": _num("longitudinal flapping angle (rad)"),
    "b": _num("lateral flapping angle (rad)"),
    "T_M": _num("main-rotor thrust (N)"),
    "T_T": _num("tail-rotor thrust (N)"),
}, desc="Rotor inputs u = (a, b, T_M, T_T); zeros with the rotors off")
DECK = _obj("heli_mj.Deck", {
    "t": _num("simulated time (s)"),
    "s": _ned("landing-pad position s_pf, NED", "m"),
    "euler": EULER,
    "v": _ned("landing-pad velocity, NED", "m/s"),
    "euler_rate": EULER_RATE,
    "normal_up": _ned("deck normal pointing up, NED", "-"),
}, desc="Deck motion (thesis eq. 6.1)")
CONTACTS = _obj("heli_mj.Contacts", {
    "t": _num("simulated time (s)"),
    "force": {"type": "object", "additionalProperties": NUM,
              "description": "contact normal force per helicopter geom (N)"},
    "total": _num("sum of the normal forces (N)"),
    "in_contact": BOOL,
}, desc="Helicopter-deck contact normal forces")
TOUCHDOWN = {"type": "object", "title": "heli_mj.Touchdown",
             "description": "The run's result (touchdown verdict and metrics), as returned"}


# -- realistic sensing: each sensor's readings, the estimate and its error --------------------
# Every reading carries its time of validity `t` (when the truth it measures was sampled) and
# its `t_arrival` (when it reached the helicopter's computer, the message's log time).


def _xyz(desc: str, unit: str) -> dict:
    return _obj(None, {k: _num(f"{k} ({unit})") for k in ("x", "y", "z")}, desc=desc)


def _reading(title: str, desc: str, props: dict) -> dict:
    return _obj(title, {"t": _num("time of validity of the reading (s)"),
                        "t_arrival": _num("time it arrived onboard (s); latency = t_arrival - t"),
                        **props}, desc=desc)


SENSOR_IMU = _reading("heli_mj.sensors.Imu", "IMU sample (gyro and accelerometer at the imu "
                      "site, body FRD axes): noise, biases and range clipping included", {
                          "gyro": _xyz("angular rate, body FRD", "rad/s"),
                          "accel": _xyz("specific force f = R^T (a - g), body FRD (at rest "
                                        "(0, 0, -9.81))", "m/s^2")})
SENSOR_GNSS = _reading("heli_mj.sensors.Gnss", "standalone GNSS fix of the antenna", {
    "position": _ned("antenna position, NED", "m"),
    "velocity": _ned("antenna velocity, NED", "m/s")})
SENSOR_RTK = _reading("heli_mj.sensors.Rtk", "RTK moving baseline", {
    "baseline": _ned("helicopter antenna minus ship antenna, NED", "m")})
SENSOR_HEADING = _reading("heli_mj.sensors.Heading", "dual-antenna GNSS heading", {
    "psi": _num("yaw (ZYX), (-pi, pi] (rad)")})
SENSOR_ALTIMETER = _reading("heli_mj.sensors.Altimeter", "downward laser altimeter", {
    "range": _num("range along the body +z beam to the deck (m), not the height")})
SENSOR_SKIDS = _reading("heli_mj.sensors.Skids", "debounced weight-on-skids switches", {
    "loaded": {"type": "object", "additionalProperties": BOOL,
               "description": "per skid: weight on it"},
    "any": BOOL})
SENSOR_TAG = _reading("heli_mj.sensors.Tag", "the pad's AprilTag seen by the downward camera: "
                      "the tag's pose in the camera frame (OpenCV: x right, y down in the image, "
                      "z along the optical axis)", {
                          "position": _xyz("tag centre in the camera frame", "m"),
                          "rotation": _xyz("rotation vector of R tag -> camera", "rad"),
                          "sigma_position": _xyz("1-sigma of position, the sensor's own claim",
                                                 "m")})
SENSOR_SHIP = _reading("heli_mj.sensors.Ship", "the ship's data link: the pad's motion from the "
                       "ship's motion reference unit", {
                           "position": _ned("pad position, NED", "m"),
                           "euler": EULER,
                           "velocity": _ned("pad velocity, NED", "m/s"),
                           "omega": RATES})
_SIGMAS = _obj(None, {"s": _ned("position 1-sigma", "m"), "v": _ned("velocity 1-sigma", "m/s"),
                      "euler": _obj(None, {k: _num(f"{k} 1-sigma (rad)")
                                           for k in ("phi", "theta", "psi")}),
                      "omega": _obj(None, {k: _num(f"{k} 1-sigma (rad/s)")
                                           for k in ("p", "q", "r")})},
               desc="square roots of the covariance's diagonal")
ESTIMATE = _obj("heli_mj.Estimate", {
    "t": _num("simulated time (s)"),
    "s": _ned("estimated position of the centre of gravity, NED", "m"),
    "v": _ned("estimated velocity, NED", "m/s"),
    "euler": EULER, "omega": RATES,
    "sigma": _SIGMAS,
    "gyro_bias": _xyz("estimated gyro bias, body FRD", "rad/s"),
    "accel_bias": _xyz("estimated accelerometer bias, body FRD", "m/s^2"),
}, desc="The EKF's 12-state (what the pilot flies on) and its 1-sigma spreads")
ESTIMATE_ERROR = _obj("heli_mj.EstimateError", {
    "t": _num("simulated time (s)"),
    "s": _ned("position estimate minus truth, NED", "m"),
    "v": _ned("velocity estimate minus truth, NED", "m/s"),
    "euler": _obj(None, {k: _num(f"{k} estimate minus truth, wrapped (rad)")
                         for k in ("phi", "theta", "psi")}),
    "omega": _obj(None, {k: _num(f"{k} estimate minus truth (rad/s)") for k in ("p", "q", "r")}),
    "nees": _num("normalised estimation error squared of (s, v, Theta) over its covariance "
                 "(9 dof; mean 9 when consistent)"),
}, desc="Estimation error (estimate minus truth) at the estimate's tick")
