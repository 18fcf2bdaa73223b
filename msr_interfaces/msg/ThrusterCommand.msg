# Thruster management output for one control period [t_k, t_k + Ts).
# header.stamp is the control instant t_k (sim time); frame_id is "chaser_body".
std_msgs/Header header

# Commanded open rates u_thr,i in [0, 1] (eq. 28): the fraction of the period thruster i
# is asked to be open. This is the signal the FDI uses.
float64[8] open_rates

# On-times the pulse modulator actually delivers, s (after minimum on-time rounding).
float64[8] on_times_s

# Modulator delay applied to every pulse of this period, tau(t_k) = tau0 + delta(t_k), s (eq. 7).
float64 delay_s

# Rise time of each pulse (linear thrust ramp up and down), s.
float64[8] rise_times_s
