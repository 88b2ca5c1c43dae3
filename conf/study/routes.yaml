# Routes (conf/route/): each named route driven four ways (basic law, compensated feed-forward,
# pure-pursuit tracker, tracker with the compensation as feed-forward) on the hard ground and
# on each sediment. Each ground's coefficients are fitted over 0-180 deg at radii around the
# routes' R = 30 m, since the routes' arcs sweep up to 180 deg and the source's fit ends at 40.
defaults:
  - source
  - _self_
name: routes
radii_m: [25.0, 30.0, 35.0]
max_theta_deg: 180.0
grounds: [hard, ooze, clay]
transfer: false
routes: [single_arc, s_curve, lawnmower]
drivers: [basic, compensated, tracker, tracker_ff]
target_error_pct: 1.0   # at the end of every arc (the issue's target for the feed-forward)
aim_error_pct: 0.5
# Over 0-180 deg the alpha passes refine b too and take three passes (with b from Eq. 7 alone
# the error at 180 deg is 1.6 % at R = 30 m; refined, 0.06 %).
refine_b: true
alpha_passes: 3
# Its 81 runs (27 per ground) go through the joblib launcher, on every core: 132-154 s on 2 cores
# (a command's hydra/launcher=... wins).
launcher: joblib
