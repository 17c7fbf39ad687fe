# Measured spindle (disk) speed of one saw.
# SI units everywhere except fields whose name carries the unit (_rpm, _hz).

# stamp = time the speed was measured; frame_id = the saw's frame (may be empty).
std_msgs/Header header

# Saw identifier, e.g. "saw1"; matches the monitor's saw_id parameter.
string saw_id

# Rotation speed in revolutions per minute (rpm), >= 0.
float64 speed_rpm
