# sample_data/: a small rendered sequence of the paper's scenario, committed to the repository.
# Regenerate bit for bit (make sample-data):
#   vio simulate -o sample_data --config configs/sample.yaml --seed 0 --render
# Keys not given here keep the defaults of configs/simulation.yaml.
trajectory:
  still_start_s: 2.0             # standing still first, as every EuRoC sequence starts: `init: auto`
                                 # takes the static initialisation, as a user's run of such a recording does
  max_duration_s: 17.0           # the still start, then the first 15 s of the 120 m circle
camera:
  resolution: [376, 240]         # half the VI-Sensor's 752x480
  focal_length: 157.5            # 315 px scaled with the resolution (same field of view)
  distortion: [-0.12, 0.015, 0.0002, -0.0001]   # mild radial-tangential distortion in the images
  rate_hz: 10.0                  # rendered frames; keyframes (tracks.csv) stay at 2.5 Hz
  border_margin_px: 4.0
render:
  enabled: true
  noise_amplitude: 0.0           # flat background between the shapes: keeps the PNGs small
  shapes_per_m2: 6.0
  png_compression: 6
