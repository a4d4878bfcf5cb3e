# Front end (`vio track`) for EuRoC-like 752x480 global-shutter images at 20 Hz.
# Every key is spelled out; the defaults live in vio_cli/frontend/config.py (FrontendConfig).
# Override on the command line with dotted keys, e.g. --set detection.max_features=200
detection:
  detector: fast              # fast | shi-tomasi
  max_features: 150
  grid_cols: 8                # features spread over grid_cols x grid_rows cells,
  grid_rows: 5                #   at most ceil(max_features / cells) per cell
  min_distance_px: 15.0       # between a new feature and any other (full-resolution pixels)
  border_px: 10               # no detections this close to the border
  fast_threshold: 15          # FAST intensity threshold (0-255)
  shi_tomasi_quality: 0.01    # goodFeaturesToTrack qualityLevel
  replenish_below: 0.9        # detect when fewer than this fraction of max_features are alive
tracking:
  use_gyro: true              # predict features from the gyro rotation (infinite homography)
  gyro_bias_source: static-start  # static-start | groundtruth | config
  gyro_bias: [0.0, 0.0, 0.0]  # rad/s, used by 'config' and when imu0 does not start still
  reference: keyframe         # KLT template: keyframe (no drift between keyframes) | previous frame
  win_size: 21                # KLT window and pyramid levels without a gyro prediction ...
  max_level: 3
  win_size_gyro: 7            # ... and with one (only translation-induced motion is left)
  max_level_gyro: 3
  max_iterations: 20
  epsilon: 0.03
  min_eigen_threshold: 0.0001
  forward_backward_px: 0.5    # drop a track whose backward KLT misses its start by more
outliers:
  method: two-point           # two-point (gyro rotation known) | five-point | none
  threshold_px: 1.0           # distance to the epipolar line, undistorted pixels
  confidence: 0.999           # five-point RANSAC
  max_iterations: 64          # two-point hypotheses
  min_points: 8               # fewer correspondences: no rejection
keyframes:
  min_parallax_px: 25.0       # median rotation-compensated displacement since the last keyframe
  min_tracked_fraction: 0.6   # or fewer of the last keyframe's tracks alive than this fraction
  max_time_gap_s: 3.0         # or this long since the last keyframe
  min_time_gap_s: 0.0
  min_track_keyframes: 2      # tracks.csv keeps tracks seen in at least this many keyframes
image:
  stride: 1                   # every stride-th frame
  downscale: 1                # 1, 2 or 4: track on sub-sampled images
  clahe: false                # contrast-limited histogram equalisation (dark images)
  clahe_clip_limit: 3.0
  clahe_tiles: 8
  on_bad_image: stop          # stop | skip (missing or unreadable image)
opencv_threads: 1             # cv2.setNumThreads
