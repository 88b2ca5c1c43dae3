"""frtv-dart's Hydra plugins: a sweeper that trusts the command's preflight checks and derives
its jobs' configs, and a launcher whose workers are forked warm."""
