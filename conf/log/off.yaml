# Tabular outputs only (trajectory.parquet, samples.csv, summary.json).
mcap: false
rerun: false
rate_hz: ${sim.output_rate_hz}   # at most sim.output_rate_hz
