"""Hydra's basic sweeper, less its second composition of every job, and quicker at the rest.

Before launching, the basic sweeper composes each job's config once more, only to check it
(about 0.1 s a job, in the launching process, before any job starts). The command's preflight
(``pipeline.preflight``) has already composed and checked every job, so when it has run, this
sweeper skips that pass; otherwise it does it as Hydra would. Its launcher gets a config
loader that derives a job's config from the previous one's when Hydra would compose the same
(``pipeline.sweep_configs``).
"""

from __future__ import annotations

from collections.abc import Sequence

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig

from pipeline import preflight
from pipeline.sweep_configs import DerivingConfigLoader


class CheckedSweeper(BasicSweeper):
    """BasicSweeper that trusts the preflight's check of every job, and whose launcher gets
    the deriving config loader."""

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction,
              config: DictConfig) -> None:
        hydra_context = HydraContext(
            config_loader=DerivingConfigLoader(hydra_context.config_loader),
            callbacks=hydra_context.callbacks)
        super().setup(hydra_context=hydra_context, task_function=task_function, config=config)

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        if not preflight.checked_commands:
            super().validate_batch_is_legal(batch)
