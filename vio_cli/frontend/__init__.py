"""Monocular front end (`vio track`): feature detection on a grid, gyro-aided KLT tracking, outlier
rejection, keyframe selection."""
