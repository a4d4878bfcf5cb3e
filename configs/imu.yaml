# IMU noise model for `vio preintegrate` and `vio optimize`.
# Continuous-time densities, the datasheet's units (as in EuRoC's imu0/sensor.yaml and
# GTSAM's PreintegrationParams, which squares them and discretises internally).
# null = take the value from the dataset's mav0/imu0/sensor.yaml.
# Override any key on the command line: --set noise.gyro_noise_density=2e-4
noise:
  gyro_noise_density: null   # rad / (s sqrt(Hz))
  acc_noise_density: null    # m / (s^2 sqrt(Hz))
  gyro_random_walk: null     # rad / (s^2 sqrt(Hz))
  acc_random_walk: null      # m / (s^3 sqrt(Hz))
# world gravity magnitude (m/s^2), along -z of the world frame (z up, as EuRoC)
gravity: 9.81
