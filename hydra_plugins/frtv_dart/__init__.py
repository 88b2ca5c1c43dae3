"""frtv-dart's Hydra plugins: a sweeper that trusts the command's preflight checks, and a
launcher whose workers are forked from the warmed-up launching process."""
