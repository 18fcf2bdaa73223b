# Navigation solution at one NAV sample (10 Hz).
# header.stamp is the publication instant (sim time); frame_id is "target_lvlh".
std_msgs/Header header

# Instant the LIDAR and attitude measurements were taken (publication minus NAV latency).
builtin_interfaces/Time measurement_stamp

# LIDAR position y_m of eq. (28): position of the target relative to the chaser,
# expressed in the target LVLH frame of eq. (29), m. The design model uses y = -y_m.
geometry_msgs/Vector3 lidar_position_m

# Chaser attitude estimate Q_chs: rotates chaser-body vectors into the Mars inertial frame.
geometry_msgs/Quaternion chaser_attitude

# Target frame estimate Q_tgt: rotates target-LVLH vectors into the Mars inertial frame.
geometry_msgs/Quaternion target_attitude

# False when NAV has no usable solution for this sample.
bool valid
