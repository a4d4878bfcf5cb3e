# `vio optimize --config configs/optimize_local_map.yaml`: configs/optimize.yaml plus a local map,
# for simulated data (`vio simulate`, whose feature ids are landmark ids; `vio track` gives every
# track a new id, so there it changes nothing). Keys not given here keep their defaults.
#
# A landmark seen again within the last 50 keyframes (20 s: on the paper's circle, one lap ago)
# rejoins its vision factor instead of starting a new one, so each lap is tied to the previous
# one; a factor keeps the views of the last 50 keyframes only, and a landmark whose factor still
# holds older views starts a new one, so each update re-eliminates at most one span of states
# (vio_cli.backend.smoother). Paper scenario, seeds 0-4: see README (`vio paper fig7 --runs 5 --config
# configs/optimize_local_map.yaml`, benchmarks/bench_optimize.py).
vision:
  max_track_gap: 0       # never split a landmark's observations on a gap ...
  max_track_span: 50     # ... but keep only those of the last 50 keyframes in its factor
  linearization_mode: HESSIAN   # with CHOLESKY: ~7x faster than JACOBIAN_SVD + QR on these dense laps
isam2:
  factorization: CHOLESKY
  relinearize_window_s: 0  # lap-to-lap corrections move states a lap (50 keyframes) back: relinearise them all
  relinearize_threshold: # and at 1 cm (the measured figures below)
    position: 0.01
    velocity: 0.01
    bias_acc: 0.01
  final_relinearizations: 0  # linearised tightly all along: the incremental estimate is final (it is 0.92x
                         # batch LM's ATE here; relinearising at the end would give batch LM's)
  relinearize_skip: 5    # lap-to-lap corrections move older states; checking every 5th update keeps iSAM2
                         # at batch LM's accuracy and the update time flat (paper scenario, seed 0:
                         # 0.031 %, batch 0.030 %, updates 7.0 -> 7.5 ms; at 10: 0.032 %, 4.0 -> 6.2 ms)
# A real IMU (`vio simulate --from` a EuRoC recording) makes CHOLESKY meet an indeterminate system;
# there use the robust pair: --set isam2.factorization=QR --set vision.linearization_mode=JACOBIAN_SVD
