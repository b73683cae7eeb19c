# The inspection's estimate of a rail surface spot irregularity (RSSI) after one train passage,
# found from the deck accelerometers (ttbi_inspect).

# stamp: simulation time of the last accelerometer sample of the passage; frame_id: "bridge".
std_msgs/Header header
# Number of the passage since the inspection node started (1, 2, ...).
uint32 pass_number
# Empty when the passage was analysed; otherwise why it was refused (one station, too low a
# sample rate, ...), and the fields below are not set.
string error
# Whether the detection score exceeds the threshold (set from defect-free passes with noise).
bool rssi_present
# Detection score and its threshold, dimensionless.
float64 score
float64 threshold
# Position of the RSSI along the span from the left bearing, m, and its standard uncertainty, m.
float64 position_m
float64 position_sigma_m
# "cavity" (a dip, e.g. a squat) or "bulge"; empty when no RSSI is present.
string kind
# Depth (cavity) or height (bulge), m, and its standard uncertainty, m.
float64 depth_m
float64 depth_sigma_m
# Length of the RSSI along the rail, m, and the range of lengths consistent with the signals, m.
float64 length_m
float64 length_min_m
float64 length_max_m
# Train speed used by the inspection, m/s.
float64 speed_mps
# Wall-clock UTC time at which the inspection node received the passage's last accelerometer
# sample (when the pass ended, as the node saw it), s since the Unix epoch (1970-01-01 00:00 UTC).
float64 pass_end_utc_s
