%YAML:1.0
sensor_type: imu
comment: simulated IMU (vio simulate; paper Sec. VIII-A)

# Sensor extrinsics wrt. the body-frame.
T_BS:
  cols: 4
  rows: 4
  data: [1.0, 0.0, 0.0, 0.0,
         0.0, 1.0, 0.0, 0.0,
         0.0, 0.0, 1.0, 0.0,
         0.0, 0.0, 0.0, 1.0]
rate_hz: 200

# inertial sensor noise model parameters (static)
gyroscope_noise_density: 0.0007     # [ rad / s / sqrt(Hz) ]
gyroscope_random_walk: 0.0004       # [ rad / s^2 / sqrt(Hz) ]
accelerometer_noise_density: 0.019  # [ m / s^2 / sqrt(Hz) ]
accelerometer_random_walk: 0.012    # [ m / s^3 / sqrt(Hz) ]
