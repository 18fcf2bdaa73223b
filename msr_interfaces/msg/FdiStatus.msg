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
