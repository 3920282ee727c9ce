# Inferred by `toda sensor infer` from 20 scans (572935 returns) of the nuscenes dataset build-bench/data/hard-cpu/target (split build-bench/data/hard-cpu/target/splits/train.txt).
# Confidences in [0, 1] (docs/sensor_inference.md):
#   beams: 32, confidence 1.00
#   inclinations (deg): 10.000 .. -30.000, smallest spacing 1.290, confidence 1.00
#   mount height (m): 1.821, confidence 1.00
#   mount x, y (m): 0.000, 0.000, confidence 1.00
#   mount roll, pitch (deg): 0.179, -0.206, confidence 1.00
#   points per channel: 1100, confidence 0.88
#   range (m): 1.85 .. 70.00, confidence 0.84
#   dropout: 0.0738 of 323584 cells, confidence 0.99
#   sweep (Hz): 10.00, confidence 0.00
# Ring channel check: 32 rings, 100.00 % of returns on their beam's ring, ordered, largest ring-vs-beam inclination gap 0.0000 deg.
# Not inferred (defaults): range noise, beam divergence, intensity calibration, mount yaw.
name: synthetic_hard_target
beams: 32
inclinations_deg:   # top beam first
  - 10.0000001
  - 8.70967749
  - 7.41935488
  - 6.12903229
  - 4.83870969
  - 3.54838711
  - 2.25806452
  - 0.967741964
  - -0.322580599
  - -1.61290318
  - -2.90322572
  - -4.19354828
  - -5.48387086
  - -6.77419345
  - -8.06451605
  - -9.35483862
  - -10.6451612
  - -11.9354838
  - -13.2258063
  - -14.5161289
  - -15.8064515
  - -17.0967741
  - -18.3870966
  - -19.6774192
  - -20.9677418
  - -22.2580644
  - -23.5483869
  - -24.8387095
  - -26.1290321
  - -27.4193547
  - -28.7096772
  - -29.9999998
points_per_channel: 1100
sweep_hz: 10
mount:
  x: 0
  y: 0
  z: 1.82075886
  roll_deg: 0.179128341
  pitch_deg: -0.206420393
  yaw_deg: -0.000322674837
range:
  min: 1.85
  max: 70
noise:
  range_sigma: 0.02
  dropout: 0.0738386323
intensity:
  normalisation: byte
  scale: 100
  gamma: 1
  falloff_exponent: 0
  reference_range: 10
beam_divergence_mrad: 3
