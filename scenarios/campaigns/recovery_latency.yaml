# How late may an isolation come (issue 12)? The recovery study's faults with the recovery on, its action
# delayed by 0, 1, 2, 5, 10, 20 and 40 s beyond the FDI's own confirmed isolation (recovery.added_latency_s),
# one variant each, every run flown once per variant on the same seed. The capture rate against the added
# latency, per fault kind, is the requirement no paper gives.
#
# 8 thrusters x 4 kinds x 1 onset (900 s: the middle of recovery.yaml's) x 3 runs = 96 fault runs per
# variant, 7 variants: 672 closed-loop flights. Validation seeds from 410000; the FDI settings are
# recovery.yaml's.
base: ../stuck_open.yaml
overrides:
  - thrusters.branch_b={}
  - fdi.scheme=paper+glr
  - fdi.threshold_m=0.0150
  - recovery.policy=switch_branch
variants:
  latency_0: [recovery.added_latency_s=0.0]
  latency_1: [recovery.added_latency_s=1.0]
  latency_2: [recovery.added_latency_s=2.0]
  latency_5: [recovery.added_latency_s=5.0]
  latency_10: [recovery.added_latency_s=10.0]
  latency_20: [recovery.added_latency_s=20.0]
  latency_40: [recovery.added_latency_s=40.0]
faults:
  thrusters: [1, 2, 3, 4, 5, 6, 7, 8]
  kinds:
    - {type: stuck_open}
    - {type: stuck_closed}
    - {type: stuck_at, value: 0.5}
    - {type: loss_of_efficiency, value: 0.5}
  onsets_s: [900.0]
  duration_s: 500.0  # active to the end of the run (1400 s)
seed_sets:
  validation: {first_seed: 410000, fault_runs_per_case: 3, fault_free_runs: 0}
