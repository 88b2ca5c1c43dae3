"""Shared fixtures: the repository's paths and the real composed config."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from pipeline import config as app_config

ROOT = Path(__file__).resolve().parent.parent
CONF_DIR = ROOT / "conf"
REFERENCE = ROOT / "data" / "reference"
# Commands run by the tests start cold, whatever server a developer has running; the warm
# server's own tests (test_server.py) start one of their own.
os.environ.setdefault("FRTV_SERVER", "off")


def _stat_fields(pid: int | str) -> list[str] | None:
    """/proc/<pid>/stat after the command name: state, ppid, pgrp, session, ...; None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def running(pid: int) -> bool:
    """Whether ``pid`` runs (ended, even if not reaped yet, it does not)."""
    fields = _stat_fields(pid)
    return fields is not None and fields[0] != "Z"


def live_processes(*, session: int | None = None, group: int | None = None) -> list[int]:
    """Pids of the live (not zombie) processes of a session or of a process group."""
    column, wanted = (3, session) if session is not None else (2, group)
    pids = []
    for entry in Path("/proc").glob("[0-9]*"):
        fields = _stat_fields(entry.name)
        if fields and int(fields[column]) == wanted and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


def compose_config(overrides=()):
    """The real config tree, composed as the CLI would with these overrides."""
    app_config.register()
    app_config.register_resolvers()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def pipeline_command(*overrides: str) -> list[str]:
    """The CLI as a user types it, run with this interpreter."""
    return [sys.executable, "-m", "pipeline", *overrides]


def run_pipeline(*overrides: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the CLI from the repository's root, its output captured as text."""
    return subprocess.run(pipeline_command(*overrides), capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


@pytest.fixture
def compose_cfg():
    return compose_config
