"""Hydra's basic sweeper, less its second composition of every job.

Before launching, the basic sweeper composes each job's config once more, only to check it
(about 0.1 s a job, in the launching process, before any job starts). The command's preflight
(``pipeline.preflight``) has already composed and checked every job, so when it has run, this
sweeper skips that pass; otherwise it does it as Hydra would.
"""

from __future__ import annotations

from typing import Sequence

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

from pipeline import preflight


class CheckedSweeper(BasicSweeper):
    """BasicSweeper that trusts the preflight's check of every job."""

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        if not preflight.checked_commands:
            super().validate_batch_is_legal(batch)
