"""The real config tree composes with every option; bad settings are refused by name."""

from pathlib import Path

import pytest

from frtv_dart.params import ConfigError
from pipeline import config as app_config
from tests.conftest import CONF_DIR, compose_config, run_pipeline

GROUPS = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name != "hydra")


def _options():
    for group in GROUPS:
        for option in sorted((CONF_DIR / group).glob("*.yaml")):
            yield group, option.stem


# Options that need a companion setting to be complete.
COMPANIONS = {("steering", "compensated"): ["steering.coefficients=coefficients.json"]}


@pytest.mark.parametrize("group,option", list(_options()))
def test_config_composes_with_every_group_option(group, option):
    cfg = compose_config([f"{group}={option}"] + COMPANIONS.get((group, option), []))
    app_config.check_stage(cfg)
    app_config.run_settings(cfg)
    app_config.to_dataclass(cfg, "study", app_config.StudyConfig)


BAD = [
    ("run.radius_m=-5", "run.radius_m"),
    ("run.radius_m=0", "run.radius_m"),
    ("run.speed_m_s=0", "run.speed_m_s"),
    ("run.direction=up", "run.direction"),
    ("run.max_heading_deg=0", "run.max_heading_deg"),
    ("run.max_heading_deg=360", "run.max_heading_deg"),
    ("run.initial_heading_deg=nan", "run.initial_heading_deg"),
    ("sim.dt_s=0", "sim.dt_s"),
    ("sim.dt_s=-0.001", "sim.dt_s"),
    ("sim.dt_s=0.5", "sim.dt_s"),
    ("sim.output_rate_hz=1000", "sim.output_rate_hz"),
    ("stage=fly", "stage"),
    ("vehicle.row_offsets_m=[-2.1,-1.9,1.1,2.1]", "vehicle.row_offsets_m"),
    ("vehicle.total_mass_kg=-1", "vehicle.total_mass_kg"),
    ("ground.points_along=4", "ground.points_along"),
    ("ground.mu_dynamic=0.9", "ground.mu_dynamic"),
]


@pytest.mark.parametrize("override,key", BAD)
def test_bad_values_are_refused_with_the_setting_named(override, key):
    cfg = compose_config([override])
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        app_config.check_stage(cfg)
        app_config.run_settings(cfg)


def test_cli_refuses_a_bad_radius_in_one_line_and_writes_nothing(tmp_path: Path):
    out = tmp_path / "run"
    proc = run_pipeline("stage=simulate", "run.radius_m=-5",
                        f"hydra.run.dir={out}", timeout=120)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines == ["error: run.radius_m must be in [1, 10000] m, got -5.0"]
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not out.exists()


def test_cli_refuses_a_non_numeric_speed_naming_it(tmp_path: Path):
    proc = run_pipeline("run.speed_m_s=fast", f"hydra.run.dir={tmp_path / 'r'}", timeout=120)
    assert proc.returncode != 0
    assert "run.speed_m_s" in proc.stderr
    assert not (tmp_path / "r").exists()


def test_cluster_launcher_configs_compose():
    from hydra import compose, initialize_config_dir

    app_config.register()
    app_config.register_resolvers()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["hydra/launcher=slurm"],
                      return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert launcher.cpus_per_task == 1 and launcher.timeout_min == 30


def test_ray_launcher_config_composes_when_the_plugin_is_installed():
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    from hydra import compose, initialize_config_dir

    app_config.register()
    app_config.register_resolvers()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["hydra/launcher=ray_cluster"],
                      return_hydra_config=True)
    assert cfg.hydra.launcher.ray.init.address == "auto"
