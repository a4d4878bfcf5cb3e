%YAML:1.0
sensor_type: camera
comment: simulated camera (vio simulate)

# Sensor extrinsics wrt. the body-frame.
T_BS:
  cols: 4
  rows: 4
  data: [0.0, 0.0, 1.0, 0.05,
         -1.0, 0.0, 0.0, 0.0,
         0.0, -1.0, 0.0, -0.02,
         0.0, 0.0, 0.0, 1.0]

rate_hz: 10
resolution: [376, 240]
camera_model: pinhole
intrinsics: [157.5, 157.5, 187.5, 119.5] #fu, fv, cu, cv
distortion_model: radial-tangential
distortion_coefficients: [-0.12, 0.015, 0.0002, -0.0001]
