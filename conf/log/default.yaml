# Every run is logged to an MCAP file (Foxglove, `rerun run.mcap`) and a Rerun recording
# (`rerun run.rrd`). The rate is independent of the physics step and at most sim.output_rate_hz.
mcap: true
rerun: true
rate_hz: ${sim.output_rate_hz}   # at most sim.output_rate_hz
