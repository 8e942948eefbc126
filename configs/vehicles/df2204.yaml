# DF2204 autonomous tractor (paper Table 3). Values in SI units unless the key says _deg / _dps.
# Every value is cited in `sources:` (paper table) or marked "assumption: <reason>".
name: df2204
description: >-
  DF2204 162 kW CVT tractor of the paper's field test (Table 3) with a rigidly mounted 3 m rear
  implement; hydraulic steering driven by a steering-wheel motor.
wheelbase_m: 3.042
max_steer_deg: 31.0
body:
  length_m: 5.817
  width_m: 2.913
  rear_overhang_m: 1.0
implement:
  length_m: 1.5
  width_m: 3.0
  hitch_offset_m: 1.0
  mounted: true
speed:
  min_mps: 0.1111
  max_mps: 3.0
  nominal_mps: 1.0
  max_accel_mps2: 0.5
realistic:
  integrator: exact
  dead_time_s: 0.25
  steer_tau_s: 0.5
  steer_rate_max_rps: 0.4
  speed_tau_s: 1.0
  accel_limit: true
  slip_bias_deg: 1.0
  slip_walk_sigma_deg: 0.3
  slip_max_deg: 2.0
  gnss_sigma_m: 0.01
  gnss_tau_s: 10.0
  heading_sigma_deg: 0.2
  heading_tau_s: 1.0
  antenna_offset_m: [1.2, 0.0]
sources:
  wheelbase_m: "Table 3: wheelbase 3042 mm"
  max_steer_deg: >-
    assumption: Table 3 gives no steering limit and its 500 mm minimum turning radius would need
    atan(3.042/0.5) = 80.7 deg; 31 deg gives R_min = L/tan(31 deg) = 5.06 m, plausible for a
    162 kW tractor
  body.length_m: "Table 3: external dimensions 5817 mm (length)"
  body.width_m: "Table 3: external dimensions 2913 mm (width)"
  body.rear_overhang_m: >-
    assumption: the 2.775 m outside the wheelbase split 1.0 m behind the rear axle (three-point
    linkage) and 1.775 m ahead of the front axle (front ballast)
  implement.length_m: "assumption: a typical 3-point mounted implement (e.g. rotary harrow)"
  implement.width_m: >-
    assumption: 3 m working width, slightly wider than the 2.913 m tractor (scenarios may
    override it with their work_width)
  implement.hitch_offset_m: "assumption: implement's front edge at the end of the linkage"
  implement.mounted: "assumption: rigidly mounted (trailed implements are not modelled)"
  speed.min_mps: "Table 3: speed 0.4 km/h (lower end of 0.4-35.22 km/h)"
  speed.max_mps: >-
    assumption: Table 3's 35.22 km/h (9.78 m/s) is road speed; the benchmark caps field work at
    3 m/s (10.8 km/h), twice the paper's fastest run (1.5 m/s simulation)
  speed.nominal_mps: "paper field test: 0.6 / 0.8 / 1.0 m/s (section 3); nominal 1.0 m/s"
  speed.max_accel_mps2: "assumption: gentle CVT acceleration for field work"
  realistic.integrator: "assumption: exact arc integration (zero-order hold over 0.01 s)"
  realistic.dead_time_s: >-
    assumption: hydraulic steering via a steering-wheel motor; the car-like lower bound from a
    widely used driving simulator is 0.24 s (its car presets); 25 physics steps of 0.01 s
  realistic.steer_tau_s: >-
    assumption: hydraulic steering is slower than the simulator's car-like 0.27 s lag
  realistic.steer_rate_max_rps: >-
    assumption: 0.4 rad/s (23 deg/s, 2.7 s lock to lock) against the car-like 5 rad/s of the
    driving simulator's car presets
  realistic.speed_tau_s: "assumption: CVT ratio changes are slow"
  realistic.accel_limit: "assumption: speed.max_accel_mps2 applies"
  realistic.slip_bias_deg: >-
    assumption: steady side slip of a tractor with a rear implement on soft soil or a side
    slope; 2 deg of slip gives a pure-pursuit offset of L_d tan(2 deg) = 7-19 cm at L_d 2-5.5 m
  realistic.slip_walk_sigma_deg: "assumption: soil changes along the track (deg per sqrt(s))"
  realistic.slip_max_deg: "assumption: the walk stays within +-2 deg of the bias"
  realistic.gnss_sigma_m: "Table 2: RTK positioning accuracy 1 cm (CGI-610)"
  realistic.gnss_tau_s: >-
    assumption: RTK errors drift over seconds to minutes (multipath, atmosphere); 10 s chosen
  realistic.heading_sigma_deg: >-
    assumption: Table 2's attitude accuracy "900 deg" is a typo and gives no value; 0.2 deg is
    typical of a dual-antenna / GNSS-INS heading
  realistic.heading_tau_s: "assumption: INS heading error correlated over about 1 s"
  realistic.antenna_offset_m: "assumption: antenna on the cab roof, 1.2 m ahead of the rear axle"
