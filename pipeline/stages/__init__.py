"""Stages: read config, call the core, write files."""
