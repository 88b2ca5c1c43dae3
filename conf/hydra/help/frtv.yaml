# `python -m pipeline --help`: what the application does, its stages and the usual commands.
app_name: frtv-dart

header: |
  frtv-dart: skid steering of the four-row tracked seabed vehicle (FRTV, 25 t) on DART,
  the source's study rebuilt and automated. Every setting is key=value; the project's README
  explains each stage, file and setting.

  == Stages (stage=...) ==
  study      the whole study (default): basic sweep, fit of a and b, alpha passes, fit,
             compensated sweep, report -> outputs/study/  (study=heldout|speeds|soils|routes)
  simulate   one turn -> outputs/runs/<name>/  (run.radius_m, run.speed_m_s, steering=...)
  route      one route of arcs and straights -> outputs/routes/<name>/  (route=..., drive.driver=...)
  fit        a, b and alpha from basic runs or the source's table  (fit.source=..., fit.alpha_sources=[...])
  index      rebuild a sweep folder's runs.parquet and samples.parquet  (index.source=...)
  report     regenerate a study's report  (report.source=...)
  calibrate  fit the model's unknown geometry to the source's basic tables

  == Examples ==
  python -m pipeline                                            the whole study
  python -m pipeline hydra/launcher=joblib hydra.launcher.n_jobs=2   its sweeps on 2 workers
  python -m pipeline stage=simulate run.radius_m=45             one turn
  python -m pipeline -m stage=simulate run.radius_m=30,40,50 run.speed_m_s=0.5,0.7   a sweep
  python -m pipeline stage=simulate --cfg job                   the resolved settings of a turn
  rerun outputs/runs/basic_right_r30_v0.7/run.rrd               replay a run

footer: |
  Launchers: hydra/launcher=joblib | submitit_local | slurm | ray_local.
  Hydra's own flags and options: --hydra-help.

template: |
  ${hydra.help.header}
  == Configuration groups (group=option) ==
  $APP_CONFIG_GROUPS

  == Settings, as composed with the overrides given ==
  $CONFIG
  ${hydra.help.footer}
