# Root config of frtv-dart. Every group mirrors a part of the code; see README.md.
defaults:
  - app_schema
  - vehicle: frtv
  - ground: hard
  - steering: basic
  - sim: default
  - _self_

stage: simulate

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
  run:
    dir: outputs/runs/${steering.law}_${run.direction}_r${num:${run.radius_m}}_v${num:${run.speed_m_s}}
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${steering.law}_${run.direction}_r${num:${run.radius_m}}_v${num:${run.speed_m_s}}
