# Safe-speed recommendation for one saw, published latched (reliable + transient-local).
# SI units everywhere except fields whose name carries the unit (_rpm, _hz).

# Values of the direction field: where the recommended speed lies relative to the current speed.
int8 BELOW=-1
int8 STAY=0
int8 ABOVE=1

# stamp = time of the data the recommendation is based on.
std_msgs/Header header

# Saw identifier, e.g. "saw1".
string saw_id

# Recommended spindle speed, in revolutions per minute (rpm).
float64 recommended_rpm

# Start of the safe (zone-free) speed window that contains recommended_rpm,
# in revolutions per minute (rpm).
float64 window_start_rpm

# End of that safe speed window, in revolutions per minute (rpm).
float64 window_end_rpm

# Distance from recommended_rpm to the nearest flutter-zone edge, in revolutions per minute (rpm).
float64 margin_rpm

# Move BELOW, STAY, or go ABOVE the current speed (one of the constants above; dimensionless).
int8 direction

# True if no safe speed can be recommended and the saw should be stopped.
bool stop_recommended

# Human-readable reason for the recommendation (free text).
string reason

# What lies between the current and the recommended speed (flutter zones, critical speeds)
# and how to get past it ("pass quickly with no feed, or stop the saw and restart"), in
# plain words; empty when the way to the recommended speed is clear (free text).
string crossing
