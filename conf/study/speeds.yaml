# The source's study repeated over speeds: how a, b and alpha depend on the driving speed.
defaults:
  - source
  - _self_
name: speeds
speeds_m_s: [0.3, 0.5, 0.7, 1.0]
