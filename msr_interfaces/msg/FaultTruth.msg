# Injected thruster fault (truth, for evaluation only; the FDI never reads it).
# header.stamp is the sim time of this sample.
std_msgs/Header header

uint8 TYPE_NONE=0
uint8 TYPE_STUCK_OPEN=1
uint8 TYPE_STUCK_CLOSED=2
uint8 TYPE_STUCK_AT=3
uint8 TYPE_LOSS_OF_EFFICIENCY=4

# Faulty thruster 1..8, 0 when the scenario has no fault.
uint8 thruster
uint8 fault_type
# c for stuck-at (open rate held at c), psi for loss of efficiency (eq. 30); 0 otherwise.
float64 value
float64 onset_s
float64 end_s
# True while onset_s <= t < end_s.
bool active
