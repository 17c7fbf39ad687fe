# One frame of evenly spaced samples from a non-contact displacement probe
# (space-fixed, reading the lateral displacement of the disk).
# SI units everywhere except fields whose name carries the unit (_rpm, _hz).

# stamp = time of the FIRST sample in samples_m; sample k was taken at
# stamp + k / sample_rate_hz. frame_id = the probe's frame (may be empty).
std_msgs/Header header

# Probe identifier, e.g. "p0"; stable across frames of the same probe.
string probe_id

# Sampling rate in hertz (Hz), > 0.
float64 sample_rate_hz

# Radial position of the probe on the disk, in metres (m), measured from the disk centre.
float64 radius_m

# Angular position of the probe in the space-fixed frame, in radians (rad), with the same
# theta convention as the solver model.
float64 angle_rad

# Lateral (axial) displacement of the disk at the probe, in metres (m), one value per sample.
float32[] samples_m
