# The recovery study (issue 12): every single-thruster fault with the recovery off and on, side by side, and
# the fault-free hours with it on. Each run is flown once per variant on the same seed (a paired comparison):
#   recovery_off: recovery.policy none, today's open loop (the FDI diagnoses, nothing acts);
#   recovery_on:  recovery.policy switch_branch: on the FDI's confirmed isolation the isolated thruster's valve closes
#        and the 8 thruster channels switch to branch B; a CAM when the corridor is left or the capture is late.
# The chaser carries branch B in both (its layout is branch A's: each B thruster beside its A twin).
#
# The FDI is paper+glr (the GLR isolates and classifies every kind; the paper's test alone isolates only excess
# thrust) with its nominal settings, except J_T = 0.0150 m: the project's rule (1.1 x the largest fault-free
# |r|, 0.013660 m) on the 122 h of fault-free selection flights of dispersed_selection.yaml's nominal variant
# (seeds 1-332). The reference 0.0135 m, chosen on 20 flights, raised 2 false alarms in 306 h on seeds
# 300000-300979 (README, "Dispersions"); a false alarm here would be a recovery action in a fault-free flight.
# Validation seeds only, from 400000, disjoint from every seed any setting was chosen on.
#
# Per variant: 8 thrusters x 4 kinds x 3 onsets x 5 runs = 480 fault runs, then 500 fault-free runs; fault-free
# flight with the recovery on, before any action: 116.0 h of pre-onset parts (the tests arm 30 s after the
# start) + 500 x 1370 s = 190.3 h, together 306.3 h >= 300 h.
base: ../stuck_open.yaml
overrides:
  - thrusters.branch_b={}
  - fdi.scheme=paper+glr
  - fdi.threshold_m=0.0150
variants:
  recovery_off: [recovery.policy=none]
  recovery_on: [recovery.policy=switch_branch]
faults:
  thrusters: [1, 2, 3, 4, 5, 6, 7, 8]
  kinds:
    - {type: stuck_open}
    - {type: stuck_closed}
    - {type: stuck_at, value: 0.5}
    - {type: loss_of_efficiency, value: 0.5}
  onsets_s: [600.0, 900.0, 1200.0]
  duration_s: 800.0  # active to the end of the run (1400 s) from every onset: a stuck thruster stays stuck
seed_sets:
  validation: {first_seed: 400000, fault_runs_per_case: 5, fault_free_runs: 500}
