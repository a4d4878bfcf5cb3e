"""Monocular front end: camera models, gyro-aided KLT tracking, outlier rejection, keyframes (`vio track`)."""
