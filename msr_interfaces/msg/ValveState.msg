# Latch valves and thruster branch as flown (the world's truth), at one control instant t_k (10 Hz).
std_msgs/Header header

# Per valve of the scenario's thrusters.valves: whether propellant flows (false from the end of its closing).
bool[] open
# The branch the drive electronics route the 8 thruster channels to over [t_k, t_k + Ts): 0 = A, 1 = B.
uint8 branch
