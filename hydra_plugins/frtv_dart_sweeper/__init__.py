"""frtv-dart's Hydra plugin: a basic sweeper that trusts the command's preflight checks."""
