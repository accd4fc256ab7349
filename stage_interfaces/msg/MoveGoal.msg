# A point-to-point move, fire-and-forget (topic) form. The service and action
# stage_interfaces/srv/Move and stage_interfaces/action/Move take the same fields.

std_msgs/Header header
# Caller-chosen identifier, echoed in logs and results.
string move_id
# Axes to move (names of tracked outputs of the plant, e.g. "x_m", "theta_y").
string[] axes
# Target position of each axis in SI units (m or rad), absolute.
float64[] targets
# Move duration in seconds (T_u multiples are enforced by the trajectory generator).
float64 duration_s
# Polynomial order of the profile: 3, 5, 6 or 7 (000 Sec. 6.4.3, Table 2.1, 002 Sec. 4.1).
uint8 polynomial_order
# Tick at which the move starts; -1 means as soon as possible.
int64 start_tick
