# Electric mobile test platform (paper Table 1). Values in SI units unless the key says _deg / _dps.
# Every value is cited in `sources:` (paper table) or marked "assumption: <reason>".
name: mobile-platform
description: >-
  The paper's 1.6 m electric mobile test platform (Table 1) with a small rigidly mounted rear
  tool; electric steering, faster than the tractor's hydraulics.
wheelbase_m: 0.9
max_steer_deg: 27.0
body:
  length_m: 1.608
  width_m: 0.8
  rear_overhang_m: 0.354
implement:
  length_m: 0.4
  width_m: 0.8
  hitch_offset_m: 0.4
  mounted: true
speed:
  min_mps: 0.0
  max_mps: 1.5
  nominal_mps: 0.8
  max_accel_mps2: 1.0
realistic:
  integrator: exact
  dead_time_s: 0.1
  steer_tau_s: 0.15
  steer_rate_max_rps: 1.0
  speed_tau_s: 0.3
  accel_limit: true
  slip_bias_deg: 0.5
  slip_walk_sigma_deg: 0.2
  slip_max_deg: 1.0
  gnss_sigma_m: 0.01
  gnss_tau_s: 10.0
  heading_sigma_deg: 0.2
  heading_tau_s: 1.0
  antenna_offset_m: [0.45, 0.0]
sources:
  wheelbase_m: "Table 1: wheelbase 900 mm"
  max_steer_deg: >-
    Table 1: front wheel rotation -27..27 deg; R_min = 0.9/tan(27 deg) = 1.77 m (the table's
    240 mm minimum turning radius is inconsistent with it and is not used)
  body.length_m: "Table 1: external dimensions 1608 mm (length)"
  body.width_m: "Table 1: external dimensions 800 mm (width)"
  body.rear_overhang_m: "assumption: equal overhangs, (1.608 - 0.9) / 2 = 0.354 m"
  implement.length_m: "assumption: a small rear tool for the platform"
  implement.width_m: "assumption: as wide as the platform (0.8 m)"
  implement.hitch_offset_m: "assumption: 4.6 cm behind the body's rear edge"
  implement.mounted: "assumption: rigidly mounted"
  speed.min_mps: "Table 1: speed 0 km/h (lower end of 0-50 km/h)"
  speed.max_mps: >-
    assumption: Table 1's 50 km/h is implausible for a 1.6 m field platform; capped at 1.5 m/s,
    above the paper's fastest platform run (1.0 m/s)
  speed.nominal_mps: "paper platform test: 0.5 / 0.8 / 1.0 m/s (section 3); nominal 0.8 m/s"
  speed.max_accel_mps2: "assumption: small electric drive"
  realistic.integrator: "assumption: exact arc integration (zero-order hold over 0.01 s)"
  realistic.dead_time_s: >-
    assumption: electric steering, faster than the car-like 0.24 s of the driving simulator
    presets; 10 physics steps of 0.01 s
  realistic.steer_tau_s: "assumption: electric steering servo, faster than the car-like 0.27 s"
  realistic.steer_rate_max_rps: "assumption: 1 rad/s servo (car-like bound: 5 rad/s)"
  realistic.speed_tau_s: "assumption: electric drive"
  realistic.accel_limit: "assumption: speed.max_accel_mps2 applies"
  realistic.slip_bias_deg: "assumption: light platform on firm ground, small steady slip"
  realistic.slip_walk_sigma_deg: "assumption: ground changes along the track (deg per sqrt(s))"
  realistic.slip_max_deg: "assumption: the walk stays within +-1 deg of the bias"
  realistic.gnss_sigma_m: "Table 2: RTK positioning accuracy 1 cm (CGI-610 on the platform)"
  realistic.gnss_tau_s: >-
    assumption: RTK errors drift over seconds to minutes (multipath, atmosphere); 10 s chosen
  realistic.heading_sigma_deg: >-
    assumption: Table 2's attitude accuracy "900 deg" is a typo and gives no value; 0.2 deg
  realistic.heading_tau_s: "assumption: INS heading error correlated over about 1 s"
  realistic.antenna_offset_m: "assumption: antenna mid-wheelbase, 0.45 m ahead of the rear axle"
