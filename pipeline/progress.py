"""Progress lines: one per finished job of a sweep, and now and then during a long run."""

from __future__ import annotations

import functools
import math
import sys
import time
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.types import RunMode
from omegaconf import OmegaConf


def job_position() -> tuple[int, int] | None:
    """(k, N) of this job in its multirun, 1-based, or None for a single run."""
    try:
        hc = HydraConfig.get()
    except ValueError:
        return None
    if hc.mode != RunMode.MULTIRUN:
        return None
    k = int(hc.job.num) + 1
    total = sweep_size(Path(hc.sweep.dir) / "multirun.yaml")
    return k, max(total, k)


def sweep_size(multirun_yaml: Path) -> int:
    """Number of jobs of a basic sweep, from the overrides Hydra saved for it (read once per
    sweep and process: parsing that file costs more than a short turn's bookkeeping)."""
    try:
        stat = multirun_yaml.stat()
    except OSError:
        return 0
    return _sweep_size(str(multirun_yaml), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=8)
def _sweep_size(multirun_yaml: str, mtime_ns: int, size: int) -> int:
    try:
        overrides = list(OmegaConf.load(multirun_yaml).hydra.overrides.task)
        parsed = OverridesParser.create().parse_overrides(overrides)
    except Exception:  # the count is a courtesy; never fail a job over it
        return 0
    return math.prod(len(list(o.sweep_string_iterator())) if o.is_sweep_override() else 1
                     for o in parsed)


def say(line: str) -> None:
    """Print one line in a single write: lines of parallel workers sharing a terminal or pipe
    then never mix, even with unbuffered output (``PYTHONUNBUFFERED``), where ``print`` writes
    the text and its newline separately."""
    sys.stdout.write(f"{line}\n")
    sys.stdout.flush()


def prefix() -> str:
    """``[k/N] `` in a multirun, empty otherwise."""
    position = job_position()
    return f"[{position[0]}/{position[1]}] " if position else ""


class RunProgress:
    """Prints the rotated angle reached every ``every_s`` seconds of wall time."""

    def __init__(self, label: str, target_deg: float, every_s: float = 5.0) -> None:
        self.label = label
        self.target_deg = target_deg
        self.every_s = every_s
        self._next = time.perf_counter() + every_s

    def __call__(self, theta_deg: float, sim_time_s: float) -> None:
        now = time.perf_counter()
        if now >= self._next:
            self._next = now + self.every_s
            say(f"  {self.label}: theta {theta_deg:.1f} of {self.target_deg:g} deg at "
                f"t = {sim_time_s:.1f} s")
