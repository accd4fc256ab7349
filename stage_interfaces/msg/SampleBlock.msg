# A block of multirate samples, the unit of every time-series topic of the cell.
#
# Time is counted in integer ticks of the base period T_u (DESIGN.md "Time: ticks,
# not floats"). The block holds num_samples samples; sample j belongs to tick
# tick + j * period_ticks. header.stamp is tick * T_u in simulated time.
#
# data is sample-major: data[j * len(channel_names) + c] is channel c of sample j,
# in the SI unit its channel name states (m, rad, N, N*m, V, rad/s, ...).

std_msgs/Header header

# Index of T_u of the first sample in this block.
int64 tick
# Spacing of consecutive samples, in ticks of T_u (1 for T_u, n_y for T_y, n_r for T_r).
uint32 period_ticks
# Number of samples in the block.
uint32 num_samples
# The base period T_u in seconds, so that a block can be read without the config.
float64 base_period_s
# Channel names, e.g. "x_m", "theta_y", "u_f_x"; one per column of data.
string[] channel_names
# num_samples * len(channel_names) values, sample-major.
float64[] data
