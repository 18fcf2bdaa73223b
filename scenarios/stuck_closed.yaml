# Fault-free reference approach: the last 20 m along V-bar to capture, in Mars orbit.
# Every value has its unit in its name; sources are given beside each value.
name: stuck_closed
description: Thruster 5 stuck closed at 600 s for 120 s.
seed: 1
time:
  control_period_s: 0.1        # Ts of NAV, GNC and FDI (paper, section 3.2.1)
  integration_step_s: 0.01     # RK4 step of the dynamics, 10 per control period (chosen)
  duration_s: 1400.0           # capture is reached at about 1317 s (guidance profile below)
mars:
  gm_m3ps2: 4.282837e+13       # JPL planetary constants (DE440), GM of Mars
  equatorial_radius_m: 3396200.0   # IAU/JPL Mars equatorial radius
  j2: 1.96045e-3               # Mars J2 (JPL gravity field, normalised to 3396.2 km)
  atmosphere:
    reference_density_kgpm3: 1.0e-13  # upper end of the 500 km exosphere density range (1e-15..1e-13 in MAVEN-era models): conservative
    reference_altitude_m: 500000.0
    scale_height_m: 30000.0    # exosphere scale height order of magnitude at 500 km (chosen)
  solar_pressure_npm2: 1.96e-6 # 4.56e-6 N/m^2 at 1 AU scaled by 1/1.524^2 (Mars mean distance)
  sun_direction_inertial: [1.0, 0.0, 0.0]   # fixed over a run (20 min of a 687-day year)
perturbations:
  j2: true
  drag: true
  srp: true
orbit:
  altitude_m: 500000.0         # circular target orbit, 500 km (reference-parameters note)
  inclination_deg: 25.0        # chosen
  raan_deg: 0.0
  argument_of_latitude_deg: 0.0
target:                        # orbiting sample container: passive sphere, 0.25 m diameter
  mass_kg: 5.0
  drag_area_m2: 0.0491         # pi * 0.125^2
  drag_coefficient: 2.2        # free-molecular flow, standard value
  srp_area_m2: 0.0491
  reflectivity_coefficient: 1.2
chaser:
  mass_kg: 2000.0              # reference-parameters note
  inertia_kgm2: [1500.0, 1800.0, 1800.0]   # body 2.5 x 2 x 2 m (reference-parameters note)
  drag_area_m2: 10.0           # body face plus solar arrays (chosen)
  drag_coefficient: 2.2
  srp_area_m2: 10.0
  reflectivity_coefficient: 1.3
  initial:
    position_lvlh_m: [-20.0, 0.0, 0.0]     # 20 m behind the target on V-bar
    velocity_lvlh_mps: [0.02, 0.0, 0.0]    # closing at the far speed of the profile
    attitude_error_deg: [0.0, 0.0, 0.0]
    rate_body_radps: [0.0, 0.0, 0.0]
thrusters:
  # 8 thrusters at the corners of the 2.5 x 2 x 2 m body, canted 55 deg from the x axis:
  # 1-4 on the +x (capture) face push -x, 5-8 on the -x face push +x. The 8 force/torque
  # columns positively span R^6 (tests/dynamics/test_dyn_thrusters.py checks it with a linear program).
  thrust_n: 22.0               # 22 N class bipropellant thruster (reference-parameters note)
  positions_body_m:
    - [1.25, 1.0, 1.0]
    - [1.25, 1.0, -1.0]
    - [1.25, -1.0, 1.0]
    - [1.25, -1.0, -1.0]
    - [-1.25, 1.0, 1.0]
    - [-1.25, 1.0, -1.0]
    - [-1.25, -1.0, 1.0]
    - [-1.25, -1.0, -1.0]
  directions_body:
    - [-0.573576, 0.0, 0.819152]
    - [-0.573576, -0.819152, 0.0]
    - [-0.573576, 0.0, -0.819152]
    - [-0.573576, 0.819152, 0.0]
    - [0.573576, 0.0, -0.819152]
    - [0.573576, 0.819152, 0.0]
    - [0.573576, 0.0, 0.819152]
    - [0.573576, -0.819152, 0.0]
  min_on_time_s: 0.015         # minimum impulse bit, reference-parameters note (10-20 ms)
  rise_time_s: 0.005           # chosen
  rise_time_uncertainty_s: 0.002
  delay:
    nominal_s: 0.1             # tau0 = Ts (paper, section 3.2.1)
    variation_bound_s: 0.03    # delta-bar, reference-parameters note (0.02-0.04 s)
    correlation_time_s: 2.0    # chosen
  valves:
    closing_time_s: 0.05       # latching isolation valves switch in 10-50 ms (chosen: the slow end); one per thruster
nav:
  lidar_noise_m: 0.002         # uniform +-2 mm per axis (reference-parameters note)
  quaternion_noise_deg: 0.02   # uniform +-0.02 deg per axis (reference-parameters note)
  latency_s: 0.1               # one NAV sample (reference-parameters note)
guidance:
  capture_position_lvlh_m: [-1.0, 0.0, 0.0]  # capture 1 m behind the target (chosen)
  closing_speed_far_mps: 0.02  # 2 cm/s at 20 m (reference-parameters note: 1-2 cm/s)
  closing_speed_near_mps: 0.01 # 1 cm/s at capture
control:                       # PD gains, chosen for this project (msr_gnc_node/control.py)
  translation_bandwidth_radps: 0.05   # 60x the orbital rate, well below the 10 Hz control rate
  translation_damping: 0.9
  attitude_bandwidth_radps: 0.3       # 6x the translation loop, so attitude settles first
  attitude_damping: 0.9
fault:
  thruster: 5
  type: stuck_closed
  onset_s: 600.0
  duration_s: 120.0
fdi:
  design: improved             # Remark 1 design (msr_fdi_node/design.py); 'paper' is the paper's own (section 3.2.1)
  eigenvalues: [-0.50, -0.51, -0.52, -0.53, -0.54, -0.55, -0.56, -0.57, -0.58]  # rad/s; 'paper': all near -0.5 (section 3.2.1); 'improved' starts from them
  threshold_m: 0.0135          # J_T (eq. 32) for 'improved': 1.1 x the largest armed fault-free |r| over 20 seeds (msr-table1); for 'paper' use 0.0646
  window_samples: 20           # N of eq. (33)
  confirmation_samples: 10     # N_c of eq. (34), the paper's section 3.3
  combination: vote            # majority vote, the paper's section 3.3
  single_residual: 1
  min_rate: 0.0                # Remark 3 off, as in the paper's simulations
  isolation: direction         # 'correlation' is eq. (33); 'direction' matches the fault force direction (authors' later work)
  scheme: paper+glr            # threshold test (32) as the fast first alarm, the GLR for every fault kind (README, "Fault kinds")
  glr:                         # msr_fdi_node/glr.py (Willsky & Jones 1976 GLR, signature-matched)
    threshold: 19.0            # h: 1.5 x the largest fault-free statistic (12.70) over selection seeds 1-20
    horizon_s: 40.0            # oldest onset searched (chosen: 3x the slowest detection seen)
    onsets_per_level: 10       # geometric onset grid: 0.1 s for the last second, 2.5 s beyond 25 s (chosen)
    confirmation_samples: 10   # as N_c of eq. (34)
    isolation_margin: 5.0      # best hypothesis e^5 times likelier than any other while it confirms (chosen)
    process_noise_mps2: 2.0e-6 # unmodelled relative acceleration per axis, m/s^2: differential J2 ~1.4e-7 at 20 m, drag and SRP differences ~1e-8 (estimates from the values above); chosen >10x
    min_excess_fraction: 0.02  # smallest credible stuck-at thrust, 0.44 N of 22 N (chosen)
    arming_s: 30.0             # filter convergence from its diffuse start (chosen)
