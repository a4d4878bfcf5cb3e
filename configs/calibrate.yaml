# `vio calibrate`: camera-IMU rotation (cam0's T_BS rotation) and time offset from natural features.
# Every key is spelled out; the defaults live in vio_cli/calibration/config.py (CalibrateConfig).
# Override on the command line with dotted keys, e.g. --set alignment.max_offset_s=0.2
pairs:
  pair_spacing: 1                # pair frame k with frame k + pair_spacing (1: consecutive, independent pairs)
  frame_stride: 1                # use every frame_stride-th frame of cam0/data.csv
  repeat_max_mean_abs_diff: 0.5  # grey levels: a frame this close to the previous one is a repeat (dropped)
  min_common_features: 20        # fewer features tracked through both frames: skip the pair
  min_inliers: 15                # fewer RANSAC inliers: skip the pair
  min_rotation_deg: 0.5          # smaller visual rotation: skip the pair (little information on R_BC)
visual:
  method: rotation-only          # rotation-only (2-point RANSAC + Kabsch) | essential (5-point) | auto (both)
  threshold_px: 1.0              # inlier threshold, undistorted pixels (x 1.25 for the 2-D rotation-only error)
  ransac_iterations: 200         # rotation-only hypotheses
  confidence: 0.999              # essential-matrix RANSAC
  auto_inlier_fraction: 0.9      # auto: essential when rotation-only keeps fewer than this fraction of its inliers
  auto_max_disagreement_deg: 2.0 #   and its rotation is this close to the rotation-only one
  seed: 0                        # RANSAC sampling
alignment:
  max_offset_s: 0.1              # grid search over [-max, +max] (t_imu = t_cam + offset)
  grid_step_s: 0.002             # grid spacing; Gauss-Newton refines to sub-millisecond
  grid_trim_fraction: 0.8        # grid cost: mean of the smallest 80 % of the squared residuals
  gyro_bias: auto                # auto (still start's mean, else estimated) | static-start | estimate | none
  estimate_parallax: true        # model the rotation the camera's displacement (lever arm / depth) fakes
  max_iterations: 20             # Gauss-Newton
  huber_k: 3.0                   # Huber weights beyond this many robust sigmas (residual norm)
  outlier_k: 6.0                 # weight 0 beyond this many
checks:
  min_pairs: 20                  # fewer usable pairs: refuse (exit 2)
  min_axis_excitation_deg: 0.5   # RMS rotation per pair off the least excited axis below this: refuse
  max_angle_ratio_error: 0.25    # gyro / camera rotation angle (median) off 1 by more: refuse
# front-end overrides (configs/frontend.yaml's keys): no gyro prediction, the rotation is the unknown
frontend_overrides: ["tracking.use_gyro=false", "outliers.method=five-point", "detection.max_features=200"]
