# Selection runs of the scheme comparison (compare_schemes.yaml): the thresholds (fdi.threshold_m,
# fdi.glr.threshold) and the GLR's settings are chosen on these, from the largest fault-free statistics
# of aggregates.md's selection table, and judged on the comparison's validation seeds (from 100000,
# disjoint from these).
#
# 8 thrusters x 4 kinds x 1 onset (900 s) x 1 run = 32 fault runs (seeds 1..32), then 50 fault-free
# runs (seeds 33..82): 50 x 1370 s + 32 x 870 s = 96 340 s = 26.8 h of armed fault-free flight.
# 82 runs of 1400 s, each flown once and replayed three times: about 10 minutes on 2 idle workers.
base: ../stuck_open.yaml
schemes: [paper, glr, paper+glr]
faults:
  thrusters: [1, 2, 3, 4, 5, 6, 7, 8]
  kinds:
    - {type: stuck_open}
    - {type: stuck_closed}
    - {type: stuck_at, value: 0.5}
    - {type: loss_of_efficiency, value: 0.5}
  onsets_s: [900.0]
  duration_s: 60.0
seed_sets:
  selection: {first_seed: 1, fault_runs_per_case: 1, fault_free_runs: 50}
