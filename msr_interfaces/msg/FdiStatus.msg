# FDI status at one NAV sample (10 Hz, sim time).
# header.stamp is the publication instant t_k of the NAV sample it answers (the FDI runs on
# the measurement taken at t_k minus the NAV latency, with the open rates commanded then).
std_msgs/Header header

uint8 VALID=0
uint8 REJECTED_NONFINITE=1
uint8 REJECTED_OUT_OF_ORDER=2
uint8 REJECTED_DUPLICATE=3
uint8 MISSING_PREVIOUS=4
uint8 REJECTED_NAV_INVALID=5
uint8 NO_COMMAND=6

# Residual r(k) of eq. (14), m, and its Euclidean norm used by decision (32).
float64[3] residual
float64 residual_norm
# Threshold J_T of eq. (32), m.
float64 threshold
# The decision test is active (the observer's start-up transient is over).
bool armed
# Decision (32): residual_norm >= threshold while armed (latched once declared).
bool detected
# Isolation (33): thruster index per residual, 1..8, 0 before isolation starts.
uint8[3] sigma
# Combined isolation index 1..8, 0 = none.
uint8 isolated_thruster
# Confirmation window (34) satisfied for isolated_thruster.
bool confirmed
# Windowed cross-correlations |(1/N) sum r_j u_thr_i| of the combining residual, per thruster.
float64[8] correlations
# Validity of the input sample (constants above); no state update unless VALID or MISSING_PREVIOUS.
uint8 validity

uint8 DETECTED_BY_NONE=0
uint8 DETECTED_BY_THRESHOLD=1
uint8 DETECTED_BY_SEQUENTIAL=2

# The scheme's own sequential test statistic (the GLR's: largest log-likelihood ratio over
# hypotheses and onsets), dimensionless, and its threshold; NaN when the scheme has none.
float64 statistic
float64 statistic_threshold
# Which test declared (constants above; latched with detected): decision (32) or the statistic.
uint8 detected_by
# Estimated fault kind, as FaultTruth's TYPE_* constants; 0 (TYPE_NONE) while none is estimated.
uint8 fault_kind
# Estimated c (stuck open 1, stuck at c) or psi (stuck closed 1, loss of efficiency) of eq. (30);
# NaN while none is estimated.
float64 magnitude
# Estimated fault onset, sim s; NaN while none is estimated.
float64 onset_estimate_s
# Per thruster, the scheme's score of an excess-thrust hypothesis (stuck open, stuck at c > u)
# and of a deficit one (stuck closed, loss of efficiency); zeros when the scheme has none.
float64[8] excess_scores
float64[8] deficit_scores
