"""Hydra multiruns: folders named by parameters, launchers, the sweep index, resuming."""

import json
import subprocess

import pandas as pd
import pytest
from omegaconf import OmegaConf

from pipeline import forkpool, sweep_configs
from tests.conftest import ROOT, compose_config, pipeline_command, run_pipeline

FAST = ["run.max_heading_deg=5", "sim.output_rate_hz=10"]


def sweep(sweep_dir, *overrides, check=True):
    proc = run_pipeline("-m", "stage=simulate", *FAST, *overrides,
                        f"hydra.sweep.dir={sweep_dir}")
    if check:
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def job_lines(proc):
    return [line for line in proc.stdout.splitlines() if line.startswith("[")
            and "/" in line.split("]")[0]]


def test_sweep_runs_one_job_per_combination_named_by_parameters(tmp_path):
    proc = sweep(tmp_path, "log=off", "run.radius_m=30,40", "run.speed_m_s=0.5,0.7")
    names = sorted(p.name for p in tmp_path.iterdir() if p.is_dir() and not p.name.startswith("."))
    expected = [f"basic_right_r{r}_v{v}_run.max_heading_deg-5_sim.output_rate_hz-10"
                for r in (30, 40) for v in (0.5, 0.7)]
    assert names == expected
    lines = job_lines(proc)
    assert len(lines) == 4
    assert {line.split("]")[0] + "]" for line in lines} == {f"[{k}/4]" for k in range(1, 5)}
    assert all("completed" in line and "s wall" in line for line in lines)

    index = pd.read_parquet(tmp_path / "runs.parquet")
    assert len(index) == 4 and set(index["status"]) == {"completed"}
    assert sorted(zip(index["radius_m"], index["speed_m_s"])) == [
        (30.0, 0.5), (30.0, 0.7), (40.0, 0.5), (40.0, 0.7)]
    assert index["error_mm_5"].notna().all() and (index["error_mm_5"] > 0).all()
    assert (index["wall_s"] > 0).all() and (index["sim_time_s"] > 0).all()
    for path in index["trajectory_path"]:
        assert (tmp_path / path).is_file()
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "runs.csv")[["radius_m", "status"]],
                                  index[["radius_m", "status"]])


def test_rerun_skips_complete_runs_and_redoes_changed_or_missing_ones(tmp_path):
    sweep(tmp_path, "log=off", "run.radius_m=30,40")
    again = sweep(tmp_path, "log=off", "run.radius_m=30,40")
    assert all("skipped" in line for line in job_lines(again)) and len(job_lines(again)) == 2

    victim = next(p for p in tmp_path.iterdir() if p.name.startswith("basic_right_r40"))
    (victim / "samples.csv").unlink()
    third = sweep(tmp_path, "log=off", "run.radius_m=30,40")
    by_radius = {("r40" if "r40" in line else "r30"): line for line in job_lines(third)}
    assert "skipped" in by_radius["r30"] and "skipped" not in by_radius["r40"]
    assert (victim / "samples.csv").is_file()

    # A setting that does not name the folder still changes the run's identity.
    changed = sweep(tmp_path, "log=off", "run.radius_m=30,40", "ground.mu_dynamic=0.45")
    assert not any("skipped" in line for line in job_lines(changed))
    forced = sweep(tmp_path, "log=off", "run.radius_m=30,40", "resume=false")
    assert not any("skipped" in line for line in job_lines(forced))


def test_a_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    proc = sweep(tmp_path, "log=off", "sim.max_tilt_deg=30,0.001")
    assert len(job_lines(proc)) == 2
    index = pd.read_parquet(tmp_path / "runs.parquet")
    assert sorted(index["status"]) == ["completed", "failed"]
    failed = index[index["status"] == "failed"].iloc[0]
    summary = json.loads((tmp_path / failed["summary_path"]).read_text())
    assert "tipped" in summary["reason"]


@pytest.mark.parametrize("launcher", ["joblib", "submitit_local", "forkpool"])
def test_parallel_launchers_give_the_same_runs_as_the_default(tmp_path, launcher):
    sweep(tmp_path / "seq", "log=off", "run.radius_m=30,40")
    extra = {"joblib": ["hydra.launcher.n_jobs=2"], "forkpool": ["hydra.launcher.n_jobs=2"],
             "submitit_local": ["hydra.launcher.timeout_min=10"]}[launcher]
    par_proc = sweep(tmp_path / "par", "log=off", "run.radius_m=30,40",
                     f"hydra/launcher={launcher}", *extra)
    assert "warm pool" not in par_proc.stderr  # forkpool: the warm pool ran the sweep
    if launcher == "forkpool":  # its workers count the sweep as the default launcher does
        assert sorted(line.split("]")[0] + "]" for line in job_lines(par_proc)) == [
            "[1/2]", "[2/2]"]
    seq = pd.read_parquet(tmp_path / "seq" / "runs.parquet").sort_values("radius_m")
    par = pd.read_parquet(tmp_path / "par" / "runs.parquet").sort_values("radius_m")
    assert list(par["status"]) == ["completed", "completed"]
    assert list(seq["error_mm_5"]) == list(par["error_mm_5"])  # bit-identical
    for a, b in zip(seq["trajectory_path"], par["trajectory_path"]):
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "seq" / a),
                                      pd.read_parquet(tmp_path / "par" / b))
    for run in seq["run"]:  # and the same job configs saved with them
        for saved in ("config.yaml", "overrides.yaml"):
            assert ((tmp_path / "par" / run / ".hydra" / saved).read_text()
                    == (tmp_path / "seq" / run / ".hydra" / saved).read_text())


def test_forkpool_chosen_in_a_config_file_warms_up_itself_with_the_same_runs(tmp_path):
    """A launcher picked by a config file, not on the command line, starts no warm pool at
    the entry: the launcher then warms up in its own process and forks from it."""
    (tmp_path / "cold.yaml").write_text(
        "defaults:\n  - config\n  - override hydra/launcher: forkpool\n  - _self_\n")
    sweep(tmp_path / "seq", "log=off", "run.radius_m=30,40")
    proc = subprocess.run(
        pipeline_command("--config-dir", str(tmp_path), "--config-name", "cold", "-m",
                         "stage=simulate", *FAST, "log=off", "run.radius_m=30,40",
                         f"hydra.sweep.dir={tmp_path / 'cold'}"),
        capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "ForkPool(" in proc.stdout + proc.stderr
    seq = pd.read_parquet(tmp_path / "seq" / "runs.parquet").sort_values("radius_m")
    cold = pd.read_parquet(tmp_path / "cold" / "runs.parquet").sort_values("radius_m")
    assert list(seq["error_mm_5"]) == list(cold["error_mm_5"])


def test_the_warm_pool_runs_a_sweep_then_exits_by_itself_once_closed():
    process = forkpool.start_warm_pool()
    assert forkpool.run_on_warm_pool({"config": None}, [], 1) == []
    forkpool.stop_warm_pool()
    assert process.exitcode == 0  # it saw its pipe close, rather than being killed


def test_an_unused_warm_pool_is_stopped_without_waiting_for_its_warm_up():
    process = forkpool.start_warm_pool()
    forkpool.stop_warm_pool()
    assert not process.is_alive() and process.exitcode != 0


def test_a_dead_warm_pool_hands_the_sweep_back_to_the_launcher():
    process = forkpool.start_warm_pool()
    process.kill()
    process.join()
    try:
        assert forkpool.run_on_warm_pool({}, [(0, [])], 1) is None
    finally:
        forkpool.stop_warm_pool()


def test_a_jobs_expected_cost_grows_with_the_length_of_its_turn():
    """What the fork-pool launcher orders jobs by, longest first."""
    cfg = compose_config()

    def cost(*overrides):
        return forkpool.expected_cost(cfg, overrides)

    assert cost("run.radius_m=60") == pytest.approx(2 * cost("run.radius_m=30"))
    assert cost("run.speed_m_s=1.4") == pytest.approx(cost("run.speed_m_s=0.7") / 2)
    assert cost("sim.dt_s=0.001") > cost("run.max_heading_deg=80") > cost()
    assert cost("run.radius_m=${oops}") == 0.0  # not a plain number: no guess, no error


def _hydra_sweep(tmp_path, sweep_overrides):
    """Hydra's own config loader and the master config of a multirun, as Hydra makes them."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.utils import create_config_search_path
    from hydra.core.utils import JobRuntime
    from hydra.types import RunMode

    from pipeline import config as app_config

    app_config.register()
    app_config.register_resolvers()
    JobRuntime.instance().set("name", "pipeline")
    loader = ConfigLoaderImpl(config_search_path=create_config_search_path(str(ROOT / "conf")))
    master = loader.load_configuration("config", run_mode=RunMode.MULTIRUN,
                                       overrides=sweep_overrides + [f"hydra.sweep.dir={tmp_path}"])
    return loader, master


def test_job_configs_derived_from_the_first_equal_hydras_own(tmp_path):
    loader, master = _hydra_sweep(tmp_path, ["stage=simulate", "run.radius_m=30,40.5",
                                             "sim.dt_s=0.004,0.005", "ground.mu_dynamic=0.4"])
    jobs = [["stage=simulate", f"run.radius_m={r}", f"sim.dt_s={dt}", "ground.mu_dynamic=0.4"]
            for r in ("30", "40.5") for dt in ("0.004", "0.005")]
    first = loader.load_sweep_config(master, jobs[0])
    for job in jobs[1:]:
        derived = sweep_configs.derive_sweep_config(first, jobs[0], job)
        composed = loader.load_sweep_config(master, job)
        assert derived is not None
        assert OmegaConf.to_yaml(derived) == OmegaConf.to_yaml(composed)
        assert OmegaConf.is_struct(derived) and not OmegaConf.is_readonly(derived.hydra)
    # The last job's own values, in its folder's name too.
    assert derived.run.radius_m == 40.5 and derived.sim.dt_s == 0.005
    assert derived.hydra.job.override_dirname == "ground.mu_dynamic-0.4_sim.dt_s-0.005"


def test_the_deriving_loader_gives_every_job_hydras_config_group_changes_included(tmp_path):
    loader, master = _hydra_sweep(tmp_path, ["stage=simulate"])
    jobs = [[f"steering={law}", f"run.radius_m={radius}"]
            for law in ("basic", "compensated") for radius in (30, 40)]
    deriving = sweep_configs.DerivingConfigLoader(loader)
    for job in jobs:
        assert (OmegaConf.to_yaml(deriving.load_sweep_config(master, job))
                == OmegaConf.to_yaml(loader.load_sweep_config(master, job)))


def test_a_primed_loader_sent_to_workers_derives_their_first_jobs_too(tmp_path):
    """The fork-pool launcher composes a sweep's first job before handing the loader to the
    warm pool (cloudpickled with the sweep's config): the workers derive from it."""
    import cloudpickle

    loader, master = _hydra_sweep(tmp_path, ["stage=simulate"])
    deriving = sweep_configs.DerivingConfigLoader(loader)
    deriving.load_sweep_config(master, ["run.radius_m=30"])
    received, received_master = cloudpickle.loads(cloudpickle.dumps((deriving, master)))
    config = received.load_sweep_config(received_master, ["run.radius_m=45"])
    assert received._template[1] == ["run.radius_m=30"]  # derived, not composed again
    assert (OmegaConf.to_yaml(config)
            == OmegaConf.to_yaml(loader.load_sweep_config(master, ["run.radius_m=45"])))


@pytest.mark.parametrize("job", [["steering=compensated"],     # a config group
                                 ["+run.extra_m=1"],           # an addition
                                 ["run.radius_m=wide"],        # a value Hydra refuses
                                 ["run={radius_m: 40}"]])      # a structure
def test_jobs_that_differ_otherwise_are_left_to_hydra(tmp_path, job):
    loader, master = _hydra_sweep(tmp_path, ["stage=simulate"])
    first = {"steering=compensated": ["steering=basic"], "+run.extra_m=1": ["+run.extra_m=2"],
             "run.radius_m=wide": ["run.radius_m=30"],
             "run={radius_m: 40}": ["run.radius_m=30"]}[job[0]]
    template = loader.load_sweep_config(master, first)
    assert sweep_configs.derive_sweep_config(template, first, job) is None


def test_index_stage_rebuilds_the_index_and_lists_incomplete_runs(tmp_path):
    sweep(tmp_path, "log=off", "run.radius_m=30,40")
    (tmp_path / "runs.parquet").unlink()
    killed = tmp_path / "basic_right_r50_killed"
    (killed / ".hydra").mkdir(parents=True)
    (killed / ".hydra" / "overrides.yaml").write_text("- run.radius_m=50\n")
    (killed / "trajectory.parquet").write_bytes(b"PAR1 truncated")
    proc = run_pipeline("stage=index", f"index.source={tmp_path}",
                        f"hydra.run.dir={tmp_path / '.index_job'}", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "3 runs" in proc.stdout
    index = pd.read_parquet(tmp_path / "runs.parquet")
    assert sorted(index["status"]) == ["completed", "completed", "incomplete"]
    assert "summary.json" in index.loc[index["status"] == "incomplete", "reason"].iloc[0]
