"""What the helicopter can know: sensors. Each sensor is a small seeded object with its own
clock (rate), latency (time of validity against time of arrival), white noise, biases and
dropouts; the loop calls `sensor.sample(t, truth...)` at every physics tick and gets back the
`Measurement`s that have arrived by then (`base`). The IMU (`imu`), GNSS, RTK moving baseline
and dual-antenna heading (`gnss`), the downward laser altimeter (`altimeter`), the
weight-on-skids switches (`skids`), the downward camera on an AprilTag (`vision`) and the
ship's data link (`ship_link`, the ship's motion reference unit) work in the thesis's frames
(NED, body FRD). The pilot and the estimators see only these. Pure numpy/scipy (OpenCV for the
camera's pose solve), except the camera's `render` mode (`vision_render`), which renders the
scene's image with MuJoCo and detects the tag in it."""
