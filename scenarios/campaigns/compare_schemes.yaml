# The comparison of the FDI schemes (issue 11): each run flies once and the paper's scheme, the GLR and
# their combination are replayed on that same flight, one results.csv row each.
#
# Validation seeds only, from 100000, each run on its own seed (runs of one seed fly the same until their
# onset, so shared seeds would count the same fault-free flight several times). The thresholds (fdi.threshold_m,
# fdi.glr.threshold) are chosen beforehand on compare_schemes_selection.yaml, whose seeds (1..82) are
# disjoint from these (a test checks it); they go in `overrides`, never chosen from these runs.
#
# Fault runs: 8 thrusters x 4 kinds x 3 onsets x 5 runs = 480.
# Armed fault-free validation flight (the tests arm 30 s after the start: the improved design's
# 6 / 0.2 rad/s, and fdi.glr.arming_s; the last status of a run ends it), before any false alarm:
#   pre-onset parts of the fault runs: 8 x 4 x 5 x ((600 - 30) + (900 - 30) + (1200 - 30)) s
#                                      = 160 x 2610 s = 417 600 s = 116.0 h
#   fault-free runs:                   500 x (1400 - 30) s = 685 000 s = 190.3 h
#   together                           1 102 600 s = 306.3 h >= 300 h (a 95 % upper bound of
#                                      3.0 / 306 h = 0.0098 false alarms per hour with none)
# 980 runs of 1400 s, each flown once and replayed twice (about 12 s of one worker per flight and replay
# here): about 2.2 hours on 2 idle workers.
base: ../stuck_open.yaml
overrides: []  # the thresholds chosen on the selection seeds, e.g. [fdi.glr.threshold=20]
schemes: [paper, paper+glr]  # the GLR alone is the statistic columns of the paper+glr rows (its ROC)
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
  validation: {first_seed: 100000, fault_runs_per_case: 5, fault_free_runs: 500}
