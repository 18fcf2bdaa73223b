# Every thruster x every fault type x 5 seeds at 1200 s for 60 s, plus 50 fault-free runs,
# on the reference scenario (issue 4). About 210 runs of 1400 s each on the in-process path.
base: ../stuck_open.yaml
overrides: [fdi.scheme=paper]  # the paper's scheme alone: README's reference table (compare_schemes.yaml adds the GLR)
faults:
  thrusters: [1, 2, 3, 4, 5, 6, 7, 8]
  kinds:
    - {type: stuck_open}
    - {type: stuck_closed}
    - {type: stuck_at, value: 0.5}
    - {type: loss_of_efficiency, value: 0.5}
  onsets_s: [1200.0]
  duration_s: 60.0
  seeds: {first: 1, count: 5}
fault_free_seeds: {first: 101, count: 50}
