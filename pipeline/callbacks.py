"""Hydra callbacks: the sweep index is rebuilt at the end of every multirun."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


class SweepIndex(Callback):
    """Writes runs.parquet / runs.csv into the sweep directory when a simulate sweep ends."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if config.get("stage") != "simulate":
            return
        from pipeline.sinks import writer
        from pipeline.stages.index import build_index, describe
        writer.drain()  # the runs' summaries may still be being written
        sweep_dir = Path(config.hydra.sweep.dir)
        if sweep_dir.is_dir():
            print(describe(build_index(sweep_dir), sweep_dir), flush=True)
