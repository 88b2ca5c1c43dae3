# The source's study: basic sweep over R = 30-60 m at 0.7 m/s, fit, alpha pass, compensated
# sweep with both compensation methods, report.
name: source
radii_m: [30.0, 40.0, 50.0, 60.0]
speeds_m_s: [0.7]
heldout_radii_m: []
methods: [source, radius]
target_error_pct: 0.8          # the source's compensated error at 40 deg
aim_error_pct: 0.2
heldout_target_error_pct: 1.0
