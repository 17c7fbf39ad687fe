# Live amplitude spectrum of one probe, for plotting.
# SI units everywhere except fields whose name carries the unit (_rpm, _hz).

# stamp = time of the first sample of the window the spectrum was computed from.
std_msgs/Header header

# Probe identifier, e.g. "p0".
string probe_id

# Spindle speed during the window, in revolutions per minute (rpm).
float64 speed_rpm

# Spacing of the frequency bins, in hertz (Hz).
float64 freq_resolution_hz

# Bin frequencies, in hertz (Hz), space-fixed frame; same length as amplitude_m.
float32[] freq_hz

# Single-sided amplitude at each bin, in metres (m).
float32[] amplitude_m
