# `vio optimize --config configs/optimize_local_map.yaml`: configs/optimize.yaml plus a local map.
# A landmark seen again within the last 50 keyframes (20 s: on the paper's circle, one lap ago)
# rejoins its vision factor instead of starting a new one, so each lap is tied to the previous
# one. Only data whose feature ids name landmarks benefit (`vio simulate`'s tracks.csv; `vio track`
# gives every track a new id). Measured (benchmarks/study_accuracy.py --local-map): see README.
# Keys not given here keep their defaults (configs/optimize.yaml).
vision:
  max_track_gap: 0       # never split a landmark's observations on a gap ...
  max_track_span: 50     # ... but keep only those of the last 50 keyframes in its factor
# QR (the default) stays: with a real IMU (EuRoC) CHOLESKY meets an indeterminate system. On a
# well-conditioned simulated IMU, --set vision.linearization_mode=HESSIAN --set isam2.factorization=CHOLESKY
# gives the same estimate 8x faster (the paper scenario: 20 ms instead of 290 ms per update).
