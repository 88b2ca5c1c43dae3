"""The frtv-dart Hydra application: ``python -m pipeline``."""
