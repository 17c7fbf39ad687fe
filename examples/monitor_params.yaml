# Parameters of the flutter monitoring node (disk-flutter monitor --ros-args --params-file THIS).
# Units are in the names (_s, _hz, _rpm, _m). Every monitor.* setting is documented in
# disk_flutter_ros/monitor/config.py and may be changed at run time (validated as a whole).
/**:
  ros__parameters:
    saw_id: saw1
    map_file: ""          # a FlutterMap JSON (disk-flutter map --out); empty: compute at start-up
    disk_file: ""         # a disk TOML; empty: the embedded default disk
    update_rate_hz: 10.0
    diagnostics_rate_hz: 2.0
    publish_spectrum: false
    float64_speed: false   # also accept std_msgs/Float64 rpm on spindle_speed_rpm
    calibrate: false       # live calibration: fit the disk model to the saw's spectra, move the zones
    calibrate_fit: rim_temperature_rise_k   # comma-separated, as disk-flutter calibrate --fit
    calibrate_window_s: 5.0                 # peaks of the last seconds of steady running are fitted
    calibrate_interval_s: 2.0               # fewest seconds between two fits
    monitor:
      window_s: 2.0
      segment_s: 1.0
      spectrum_rate_hz: 5.0
      min_freq_hz: 1.5
      max_freq_hz: 2000.0
      peak_snr: 6.0
      min_peak_amplitude_m: 2.0e-07
      max_peaks: 8
      match_tolerance_hz: 1.0
      match_tolerance_rel: 0.02
      runout_orders: 1
      growth_window_s: 3.0
      growth_min_points: 5
      growth_threshold_1_s: 0.2
      lockin_window_s: 3.0
      lockin_min_speed_change_rpm: 40.0
      lockin_max_spread_hz: 0.4
      approach_margin_rpm: 50.0
      critical_margin_rpm: 20.0
      approach_horizon_s: 5.0
      speed_trend_window_s: 2.0
      hysteresis_rpm: 20.0
      amplitude_hysteresis_ratio: 0.2
      flutter_amplitude_m: 0.0005
      resonance_amplitude_m: 0.0001
      min_dwell_s: 3.0
      confirm_count: 1
      speed_timeout_s: 1.0
      probe_timeout_s: 1.0
      gap_tolerance_s: 0.005
      gap_fill_max_s: 0.1
      fault_hold_s: 2.0
      saturation_m: 0.002
      flat_std_floor_m: 1.0e-09
      flat_window_s: 0.5
      max_speed_rpm: 10000.0
      max_sample_rate_hz: 200000.0
      max_probes: 16
      expected_probes: [""]   # e.g. [p0, p1, p2, p3]: missing ones are reported; [""] = any
      operating_min_rpm: 0.0
      operating_max_rpm: .inf
      recommend_margin_rpm: 75.0
      recommend_critical_margin_rpm: 45.0
