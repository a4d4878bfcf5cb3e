# `vio optimize --config configs/optimize_local_map.yaml`: configs/optimize.yaml plus a local map.
# A landmark seen again within the last 50 keyframes (20 s: on the paper's circle, one lap ago)
# rejoins its vision factor instead of starting a new one, so each lap is tied to the previous
# one. Only data whose feature ids name landmarks benefit (`vio simulate`'s tracks.csv; `vio track`
# gives every track a new id). Paper scenario, seeds 0-4: ATE 0.026 % of the distance (defaults:
# 0.116 %), but update time grows with the laps (benchmarks/study_accuracy.py --local-map).
# Keys not given here keep their defaults (configs/optimize.yaml).
vision:
  max_track_gap: 0       # never split a landmark's observations on a gap ...
  max_track_span: 50     # ... but keep only those of the last 50 keyframes in its factor
isam2:
  relinearize_skip: 1    # check every update: with skip 10 iSAM2 stays 12-30 % above batch LM's RMSE here
# QR (the default) stays: with a real IMU (EuRoC) CHOLESKY meets an indeterminate system. On a
# well-conditioned simulated IMU, --set vision.linearization_mode=HESSIAN --set isam2.factorization=CHOLESKY
# gives the same estimate ~8x faster (paper scenario, seed 0, relinearize_skip 10: 11 s instead of 86 s).
