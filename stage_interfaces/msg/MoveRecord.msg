# A move the trajectory generator accepted, as it scheduled it: the cell's move log, recorded in the
# bag (one message per accepted move, in the order accepted). header.stamp is start_tick * T_u.

std_msgs/Header header
# The caller's identifier (service, action or topic request).
string move_id
# How the move came: "service", "action" or "topic".
string source
# Axes and absolute targets (SI units, m or rad), as requested.
string[] axes
float64[] targets
float64 duration_s
uint8 polynomial_order
# The start tick the caller asked for; -1 means as soon as possible.
int64 requested_start_tick
# The ticks the move was scheduled at: it starts at start_tick and ends at end_tick.
int64 start_tick
int64 end_tick
# The action result's evaluation window ends at this tick (inclusive): end_tick plus the settling window.
int64 window_end_tick
