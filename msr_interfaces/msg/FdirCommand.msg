# Recovery (FDIR) decision after the FDI status of one NAV sample (10 Hz, sim time).
# header.stamp is the instant t_k of the FDI status it answers. Thruster management and the thruster
# drive electronics (the world) act on it from the next control period, [t_k + Ts, t_k + 2 Ts).
std_msgs/Header header

uint8 MODE_NOMINAL=0
uint8 MODE_RECONFIGURED=1
uint8 MODE_CAM=2
# Where the recovery stands after this sample; it only moves forward.
uint8 mode

uint8 ACTION_NONE=0
uint8 ACTION_SWITCH_BRANCH=1
uint8 ACTION_CLOSE_VALVE=2
uint8 ACTION_CAM=3
# What was decided at this sample; ACTION_NONE at every other.
uint8 action

# The branch the 8 thruster channels drive: 0 = A (thrusters 1..8), 1 = B (thrusters 9..16).
uint8 branch
# The channels thruster management may allocate to (false: its thruster's valve is closed).
bool[8] channel_available
# Per valve of the scenario's thrusters.valves, whether it is commanded closed.
bool[] valve_closed
# The thruster the reconfiguration answers (the FDI's confirmed isolation), 1..8; 0 before any.
uint8 isolated_thruster
# The rule that decided at this sample, in words; empty when none did.
string reason
