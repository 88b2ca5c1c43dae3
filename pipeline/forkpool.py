"""The machinery of the fork-pool launcher (``hydra/launcher=forkpool``).

Workers are forked from a process that has already imported what a job needs and loaded the
compiled force element, so that they start warm. That process is, by preference, a *warm pool*
forked at the command's entry (``start_warm_pool``): it warms up on the other core while the
command itself composes and checks its config, and when the launcher hands it the sweep it
forks the workers. Without one (the launcher chosen in a config file rather than on the
command line, or the warm pool gone), the launcher warms up in its own process and forks.

It lives outside the ``hydra_plugins`` package on purpose: Hydra's plugin scanner re-executes
plugin modules, which would reset the state the forked workers inherit and redefine the
functions they run.
"""

from __future__ import annotations

import ctypes
import gc
import multiprocessing
import os
import signal
import warnings
from collections.abc import Sequence
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, run_job, setup_globals
from omegaconf import OmegaConf, open_dict

# What the forked workers inherit instead of receiving it pickled with every job.
INHERITED: dict[str, Any] = {}

_PR_SET_PDEATHSIG = 1  # prctl(2)

# Settings that set how long a turn takes, for ordering jobs longest first.
_COST_KEYS = ("run.radius_m", "run.speed_m_s", "run.max_heading_deg", "sim.dt_s")


def warm_up() -> None:
    """Import the simulate stage, the simulator and the sinks, and load the compiled kernel."""
    import numpy as np

    import frtv_dart.simulate  # noqa: F401  (DART and the force element, for the workers)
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


def expected_cost(config, overrides: Sequence[str]) -> float:
    """Simulated steps of a job's turn, roughly (radius x heading / speed / dt), from its
    overrides over the sweep's config; 0 when a value is not a plain number."""
    values = {key: OmegaConf.select(config, key) for key in _COST_KEYS}
    for override in overrides:
        key, _, value = override.partition("=")
        if key in values:
            values[key] = value
    try:
        radius, speed, heading, dt = (float(values[k]) for k in _COST_KEYS)
        return radius * heading / speed / dt
    except (TypeError, ValueError, ZeroDivisionError):
        return 0.0


def run_jobs(jobs: list[tuple[int, list[str]]], workers: int) -> list[JobReturn]:
    """Fork ``workers`` workers from this (warm) process and run ``jobs`` on them, longest
    first so that no long turn is left alone at the end; results come back in job order."""
    config = INHERITED["config"]
    _prime_sweep_size(config)
    order = sorted(range(len(jobs)), key=lambda k: -expected_cost(config, jobs[k][1]))
    # Keep the garbage collector off everything imported so far: a worker would otherwise
    # walk (and copy, page by page) the whole inherited heap at each full collection.
    gc.freeze()
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        done = pool.starmap(execute, [jobs[k] for k in order], chunksize=1)
    results: list[JobReturn | None] = [None] * len(jobs)
    for k, ret in zip(order, done):
        results[k] = ret
    return results  # type: ignore[return-value]


def _prime_sweep_size(config) -> None:
    """Count the sweep's jobs once here, for the ``[k/N]`` of every worker's lines."""
    from pathlib import Path

    from pipeline import progress
    try:
        progress.sweep_size(Path(str(config.hydra.sweep.dir)) / "multirun.yaml")
    except Exception:  # a courtesy only; each worker counts for itself otherwise
        pass


class _WarmPool:
    """The warm pool's process, and the pipe the launcher talks to it through."""

    def __init__(self) -> None:
        context = multiprocessing.get_context("fork")
        self.conn, child = context.Pipe()
        # Not a daemon: a daemon may not fork the workers. It exits when the pipe closes.
        self.process = context.Process(target=_serve, args=(child, self.conn, os.getpid()),
                                       name="frtv-warm-pool")
        self.process.start()
        child.close()
        self.used = False  # whether a sweep was handed to it


def _die_with(parent_pid: int) -> None:
    """Have the kernel kill this process when the command's process dies (Linux), so that a
    command killed mid-sweep does not leave its sweep running; its workers, left without
    jobs, exit once their current run is written."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the pool exits at its pipe's end instead
        return
    if os.getppid() != parent_pid:  # the command died before the request was in place
        os._exit(1)


def _serve(conn, launcher_end, parent_pid: int) -> None:
    """The warm pool: warm up, then run each sweep handed over until the pipe closes."""
    _die_with(parent_pid)
    import cloudpickle
    launcher_end.close()  # our inherited copy of it would keep the pipe from ever closing
    try:
        try:
            warm_up()
        except Exception:  # an optimisation only: each job imports what it lacks itself
            pass
        while True:
            try:
                message = conn.recv_bytes()
            except EOFError:
                return
            try:
                state, jobs, workers = cloudpickle.loads(message)
                INHERITED.update(state)
                reply = ("ok", run_jobs(jobs, workers))
            except Exception as exc:  # the launcher then runs the sweep itself
                reply = ("error", f"{type(exc).__name__}: {exc}")
            conn.send(reply)
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the command reports
        return


_warm_pool: _WarmPool | None = None


def start_warm_pool() -> multiprocessing.process.BaseProcess:
    """Fork the warm pool now, so that its warm-up overlaps this process's start-up; returns
    its process."""
    global _warm_pool
    if _warm_pool is None:
        _warm_pool = _WarmPool()
    return _warm_pool.process


def stop_warm_pool() -> None:
    """Close the warm pool: once it has run a sweep it is idle and exits as its pipe closes;
    one never used (a refused command, a sweep of another launcher) is only importing, and is
    stopped at once rather than waited for."""
    global _warm_pool
    pool, _warm_pool = _warm_pool, None
    if pool is None:
        return
    pool.conn.close()
    if not pool.used:
        pool.process.terminate()
    pool.process.join(timeout=10)
    if pool.process.is_alive():
        pool.process.kill()
        pool.process.join()


def run_on_warm_pool(state: dict[str, Any], jobs: list[tuple[int, list[str]]],
                     workers: int) -> list[JobReturn] | None:
    """Run a sweep on the warm pool; None when there is none or it failed before running it
    (the caller then runs the sweep itself, and runs already whole are skipped by resume)."""
    global _warm_pool
    if _warm_pool is None or not _warm_pool.process.is_alive():
        return None
    import cloudpickle
    _warm_pool.used = True
    try:
        _warm_pool.conn.send_bytes(cloudpickle.dumps((state, jobs, workers)))
        status, value = _warm_pool.conn.recv()
    except (OSError, EOFError):
        _warm_pool = None
        return None
    if status != "ok":
        warnings.warn(f"the warm pool could not run the sweep ({value}); running it here")
        return None
    return value
