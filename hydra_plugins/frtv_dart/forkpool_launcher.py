"""A Hydra launcher that runs jobs in worker processes forked warm: imports done, kernel loaded.

A turn simulates in a fraction of a second, less than a fresh worker takes to start and import
(joblib's loky workers: about 1.3 s each). This launcher forks its workers from a process that
has already imported what a job needs and loaded the compiled force element (see
``pipeline.forkpool``), so they start with all of it in memory. Jobs go to the workers one at a
time, longest turn first; results come back in job order. Linux only (fork); use
hydra/launcher=joblib elsewhere.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, configure_log, filter_overrides, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig

from pipeline.sweep_configs import DerivingConfigLoader

log = logging.getLogger(__name__)


class ForkPoolLauncher(Launcher):
    """Runs a sweep's jobs on ``n_jobs`` forked workers (-1: one per CPU)."""

    def __init__(self, n_jobs: int = -1) -> None:
        self.n_jobs = n_jobs
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction,
              config: DictConfig) -> None:
        self.config = config
        self.task_function = task_function
        self.hydra_context = hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]],
               initial_job_idx: int) -> Sequence[JobReturn]:
        setup_globals()
        assert self.config is not None and self.hydra_context is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        workers = self.n_jobs if self.n_jobs > 0 else (os.cpu_count() or 1)
        workers = max(1, min(workers, len(job_overrides)))
        log.info(f"ForkPool({workers} workers) is launching {len(job_overrides)} jobs, "
                 f"sweep output dir : {sweep_dir}")
        for idx, overrides in enumerate(job_overrides):
            log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
        from pipeline import forkpool
        state = {"hydra_context": self.hydra_context, "config": self.config,
                 "task_function": self.task_function, "singletons": Singleton.get_state()}
        jobs = [(initial_job_idx + i, list(o)) for i, o in enumerate(job_overrides)]
        loader = self.hydra_context.config_loader
        if isinstance(loader, DerivingConfigLoader) and jobs:
            # Compose the first job here, while the warm pool may still be warming up: the
            # workers receive it with the loader and derive every job from it.
            loader.load_sweep_config(self.config, jobs[0][1])
        results = forkpool.run_on_warm_pool(state, jobs, workers)
        if results is None:  # no warm pool started at the entry: warm up here, then fork
            forkpool.warm_up()
            forkpool.INHERITED.update(state)
            results = forkpool.run_jobs(jobs, workers)
        return results
