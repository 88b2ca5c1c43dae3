# Root config of frtv-dart. Every group mirrors a part of the code; see README.md.
defaults:
  - app_schema
  - vehicle: frtv
  - ground: hard
  - steering: basic
  - sim: default
  - log: default
  - study: source
  - _self_

stage: study      # study (the whole study) | simulate | index | fit | report
resume: true      # skip a run whose folder already holds it, complete, with the same config

index:
  source: null        # stage=index: the sweep directory to index
fit:
  source: null        # stage=fit: a sweep directory of basic runs, or a CSV in the source's layout
  alpha_source: null  # and a sweep directory of runs driven with the a, b compensation alone
  min_radii: 2        # an angle needs samples at this many radii to enter the fit
report:
  source: null        # stage=report: a study directory

# One commanded turn. The study's conditions: V_n = 0.7 m/s, R = 30, 40, 50, 60 m, right turn.
run:
  radius_m: 30.0
  speed_m_s: 0.7
  direction: right
  initial_heading_deg: 0.0
  max_heading_deg: 40.0
  theta_step_deg: 5.0
  ramp_s: 0.5          # smooth start-up of the commanded speeds (not given by the study)
  time_limit_s: null   # null: three times the ideal driving time, plus 10 s

hydra:
  job:
    chdir: false
    # A run's folder is named by its law, direction, radius and speed, plus any other setting
    # given on the command line (so that sweeping over it never puts two runs in one folder).
    config:
      override_dirname:
        kv_sep: "-"
        item_sep: "_"
        exclude_keys: [stage, steering, steering.coefficients, steering.method, steering.use_alpha,
                       run.radius_m, run.speed_m_s, fit.source, fit.alpha_source, report.source,
                       run.direction, log, log.mcap, log.rerun, log.rate_hz, index.source, resume,
                       hydra/launcher, hydra.launcher.n_jobs]
  sweeper:
    # Hydra's basic sweeper, minus a second composition of every job: the preflight did it.
    _target_: hydra_plugins.frtv_dart.checked_sweeper.CheckedSweeper
  callbacks:
    sweep_index:
      _target_: pipeline.callbacks.SweepIndex
  run:
    dir: outputs/${job_dir:${stage},${run_name:${steering.law},${steering.method},${steering.use_alpha},${run.direction},${run.radius_m},${run.speed_m_s},${hydra:job.override_dirname}}}
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${run_name:${steering.law},${steering.method},${steering.use_alpha},${run.direction},${run.radius_m},${run.speed_m_s},${hydra:job.override_dirname}}
