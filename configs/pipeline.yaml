# `vio run --config configs/pipeline.yaml`: how the stages are chained.
# Per-stage config files (one parameter file per module), relative to this file;
# null = the stage's built-in defaults.
track: frontend.yaml
preintegrate: imu.yaml
optimize: optimize.yaml
evaluate: evaluate.yaml
# bias the preintegration linearises about: zero (the back end estimates the bias and
# corrects the preintegrated measurements to first order, eq. 44) or groundtruth (studies)
preintegration_bias: zero
# first state of the back end: auto = static where the IMU stands still at the first keyframe, else
# visual-inertial (a moving start); groundtruth | static | visual-inertial force one (groundtruth: studies)
init: auto
# trajectory alignment used by `vio evaluate`: posyaw (4-DoF, right for VIO), se3, sim3, none
align: posyaw
