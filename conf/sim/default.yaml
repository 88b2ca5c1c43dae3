# Time stepping. 5 ms is converged for the default contact law (halving it changes the 40 deg
# error by far under 1 %); stiffer ground or sharper friction may need less.
dt_s: 0.005
settle_s: 0.5          # time at rest on the ground before driving starts
output_rate_hz: 20.0   # rate of trajectory.parquet, independent of the physics step
