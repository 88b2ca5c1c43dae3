# Parallel on this machine, workers forked from the launching process once it has imported
# everything a run needs (a fresh joblib worker takes ~1.3 s to start, longer than a turn).
# python -m pipeline -m hydra/launcher=forkpool run.radius_m=30,40,50,60
_target_: hydra_plugins.frtv_dart.forkpool_launcher.ForkPoolLauncher
n_jobs: -1   # workers; -1: one per CPU
