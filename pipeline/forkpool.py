"""The machinery of the fork-pool launcher (``hydra/launcher=forkpool``).

It lives outside the ``hydra_plugins`` package on purpose: Hydra's plugin scanner re-executes
plugin modules, which would reset the state the forked workers inherit and redefine the
functions they run.
"""

from __future__ import annotations

from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, run_job, setup_globals
from omegaconf import open_dict

# What the forked workers inherit instead of receiving it pickled with every job.
INHERITED: dict[str, Any] = {}


def warm_up() -> None:
    """Import the simulate stage and the sinks, and load the compiled kernel, before forking."""
    import numpy as np

    from frtv_dart.contact import TrackContact
    from frtv_dart.forces import VehicleForces
    from frtv_dart.params import GroundParams, VehicleParams
    from pipeline.sinks import mcap_sink, rerun_sink  # noqa: F401  (imported for the workers)
    from pipeline.stages import simulate  # noqa: F401

    vehicle = VehicleParams()
    forces = VehicleForces(TrackContact(vehicle, GroundParams()), vehicle.sprocket_radius_m,
                           buoyancy_n=1.0, buoyancy_height_m=1.0)
    forces.update(np.zeros(10), np.zeros(10), np.zeros(4))  # loads the cached compiled kernel


def execute(idx: int, overrides: list[str]) -> JobReturn:
    """Run job ``idx`` in a forked worker, as Hydra runs a job, and return its outcome."""
    hydra_context, config, task_function = (INHERITED["hydra_context"], INHERITED["config"],
                                            INHERITED["task_function"])
    setup_globals()
    Singleton.set_state(INHERITED["singletons"])
    sweep_config = hydra_context.config_loader.load_sweep_config(config, overrides)
    with open_dict(sweep_config):
        sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
        sweep_config.hydra.job.num = idx
    HydraConfig.instance().set_config(sweep_config)
    try:
        ret = run_job(hydra_context=hydra_context, config=sweep_config,
                      task_function=task_function, job_dir_key="hydra.sweep.dir",
                      job_subdir_key="hydra.sweep.subdir")
    except SystemExit as exc:  # a refused job must not kill the worker (the pool would wait)
        return JobReturn(overrides=overrides, status=JobStatus.FAILED,
                         _return_value=RuntimeError(f"job exited with status {exc.code}"))
    # Only the outcome travels back: the configs hold classes that do not pickle, and the
    # run's own record is on disk already.
    failure = None
    if ret.status != JobStatus.COMPLETED:
        failure = RuntimeError(f"{type(ret._return_value).__name__}: {ret._return_value}")
    return JobReturn(overrides=ret.overrides, working_dir=ret.working_dir,
                     task_name=ret.task_name, status=ret.status, _return_value=failure)
