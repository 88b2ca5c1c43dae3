# A Ray cluster (needs `pip install -e ".[ray]"`): connects to a running cluster's head.
# ray start --head   (or your cluster's address in RAY_ADDRESS)
# python -m pipeline -m hydra/launcher=ray_cluster run.radius_m=30,40,50,60
defaults:
  - ray

ray:
  init:
    address: auto        # the running cluster; `local` would start one on this machine
  remote:
    num_cpus: 1
