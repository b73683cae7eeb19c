# The inspection's passes of one bridge combined (ttbi_inspect.estimator.fusion: their evidence,
# not their verdicts) and the RSSI depth's trend over them (ttbi_inspect.estimator.trend),
# published by ttbi_inspect.inspect_node after each inspected train passage. A value the fusion
# does not have (no RSSI, no second stage, fewer than 3 passes for the trend) is NaN.

# stamp: wall-clock UTC time at which the newest fused passage ended (pass_end_utc_s of its
# RssiEstimate); frame_id: "bridge".
std_msgs/Header header
# Empty when the passes were fused; otherwise why they could not be, and the fields below are
# not set (the per-pass arrays still are).
string error
# Passages the node keeps (at most its history_size) and those fused here (the most recent ones,
# at most its fuse_max_passes).
uint32 passes_in_history
uint32 passes_fused
# Whether the fused detection score exceeds the threshold; the score and threshold, dimensionless.
bool rssi_present
float64 score
float64 threshold
# Where the fused first stage (the passes' combs summed) peaks along the span, m.
float64 first_stage_position_m
# Position of the RSSI along the span from the left bearing, m, and its standard uncertainty, m.
float64 position_m
float64 position_sigma_m
# "cavity" or "bulge"; empty when not estimated.
string kind
# Depth (cavity) or height (bulge) from all fused passes together, m, its standard uncertainty, m,
# and its 95 % range (the shortest interval holding 95 % of the posterior), m.
float64 depth_m
float64 depth_sigma_m
float64 depth_min_m
float64 depth_max_m
# Length of the RSSI along the rail, m, and its 95 % range, m.
float64 length_m
float64 length_min_m
float64 length_max_m

# The depth's straight-line trend over the fused passes, d(t) = trend_depth_at_mean_m +
# trend_rate_m_per_s * (t - trend_mean_utc_s), with t the pass end times below.
# Passages in the trend (0: no trend, with fewer than 3 passes or all at one time).
uint32 trend_passes
# Rate of change of the depth, m per second (positive: growing), and its standard error, m/s.
float64 trend_rate_m_per_s
float64 trend_rate_sigma_m_per_s
# One-sided p-value of growth (likelihood ratio against a constant depth) and the level below
# which a positive rate is reported as growth.
float64 trend_p_value
float64 trend_alpha
bool growing
# The fitted depth at the passes' mean time, m, and that time, UTC, s since the Unix epoch.
float64 trend_depth_at_mean_m
float64 trend_mean_utc_s

# Per fused passage, oldest first (one entry each, all arrays of length passes_fused):
# its pass_number (as in its RssiEstimate) and when it ended (wall-clock UTC, s since the Unix epoch);
uint32[] pass_numbers
float64[] pass_end_utc_s
# the train speed the inspection used, m/s;
float64[] pass_speed_mps
# its second stage refined at the fused position: the position, m, and its standard uncertainty, m;
float64[] pass_position_m
float64[] pass_position_sigma_m
# its depth there (this passage's evidence alone), m, its standard uncertainty, m, and its 95 % range, m.
float64[] pass_depth_m
float64[] pass_depth_sigma_m
float64[] pass_depth_min_m
float64[] pass_depth_max_m
