# Flutter assessment of one saw, published latched (reliable + transient-local).
# SI units everywhere except fields whose name carries the unit (_rpm, _hz).

# Severity levels, same values as diagnostic_msgs/DiagnosticStatus.
uint8 OK=0
uint8 WARN=1
uint8 ERROR=2
uint8 STALE=3

# Values of the state field.
string STATE_OK="OK"
string STATE_APPROACHING="APPROACHING"
string STATE_FLUTTER="FLUTTER"
string STATE_LOCKED_IN="LOCKED_IN"
string STATE_RESONANCE="RESONANCE"
string STATE_STALE="STALE"
string STATE_SENSOR_FAULT="SENSOR_FAULT"

# stamp = time of the data the assessment is based on (not the wall clock at publish).
std_msgs/Header header

# Saw identifier, e.g. "saw1".
string saw_id

# Severity, one of OK, WARN, ERROR, STALE above (dimensionless).
uint8 level

# Alarm state, one of the STATE_* strings above.
string state

# Spindle speed the assessment refers to, in revolutions per minute (rpm).
float64 speed_rpm

# Label of the predicted flutter zone the speed is in, or else the nearest one
# (empty if the map has no zone).
string zone

# Start of that zone, in revolutions per minute (rpm).
float64 zone_start_rpm

# End of that zone, in revolutions per minute (rpm).
float64 zone_end_rpm

# Distance from speed_rpm to the zone, in revolutions per minute (rpm); 0 inside the zone.
float64 distance_to_zone_rpm

# Frequency of the dominant measured spectral peak, in hertz (Hz), space-fixed frame.
float64 dominant_freq_hz

# Label of the predicted Campbell line that explains the dominant peak, e.g. "BW(2,0)";
# empty if the peak is unexplained.
string matched_line

# Predicted frequency of the matched line at speed_rpm, in hertz (Hz).
float64 matched_line_freq_hz

# Exponential growth rate of the dominant peak's amplitude, in 1/s (> 0 means growing).
float64 growth_rate_1_s

# Amplitude of the dominant peak, in metres (m).
float64 amplitude_m

# True if the vibration is locked in (limit-cycle flutter that persists).
bool locked_in

# Human-readable explanation for operators (free text).
string message

# Identity of the flutter map the node runs on: the first 16 hex digits of the SHA-256 of
# its disk model's canonical JSON (a display compares it with the map it draws).
string map_id
