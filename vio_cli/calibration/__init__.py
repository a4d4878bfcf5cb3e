"""Camera-IMU rotation and time offset from natural features (`vio calibrate`)."""
