# Options of `vio evaluate` (accuracy against ground truth). Every key is spelled out with its default.
# Override on the command line: --set rpe.delta=1.0 --set rpe.unit=seconds
#
# Alignment of the estimate to the ground truth before ATE/RPE:
#   posyaw: 4 DoF (translation + yaw), right for VIO (roll and pitch are observable)
#   se3 / sim3: Umeyama (sim3 also scale: monocular VO without IMU); none: as given
align: posyaw
association:
  method: interpolate    # ground truth interpolated at the estimate's times | nearest (evo's default)
  max_diff_s: 0.01       # largest time difference of an associated pair (s)
rpe:
  delta: 1.0             # in frames: consecutive poses (evo's default)
  unit: frames           # frames | seconds | meters
  rel_tol: 0.1           # accepted relative deviation of a pair's spacing (seconds, meters)
  all_pairs: false       # false: consecutive non-overlapping pairs (evo's default)
relative_error:          # the odometry metric of the paper's Fig. 15 (rpg_trajectory_evaluation)
  segment_lengths_m: []  # e.g. [10, 40, 90, 160, 250, 360]; empty: fractions of the GT path length
  segment_fractions: [0.1, 0.2, 0.3, 0.4, 0.5]
  max_length_deviation: 0.2   # end accepted within this * L of start + L
  align: posyaw          # posyaw | se3: how each sub-trajectory is aligned at its start
nees:                    # eq. 56-58, when covariance.csv is present
  tail_probability: 0.025     # per tail of the chi-square acceptance region
  align: auto            # none: estimate as given (simulation); same: after the ATE alignment; auto: same
                         # for a run that did not start from the ground truth (its own world frame), else none
plots:
  enabled: true
  dpi: 110
