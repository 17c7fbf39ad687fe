# Dask settings for the workers of a `disk-flutter fleet` cluster (the local cluster of
# `fleet` uses the same: disk_flutter_ros/fleet/driver.py LOCAL_CLUSTER_CONFIG, where the
# measured reasons are; tests/test_fleet.py checks the two agree).
# Copy to ~/.config/dask/ on every worker machine, or point DASK_CONFIG at its folder,
# before starting `dask worker`.
distributed:
  nanny:
    pre-spawn-environ:
      # dask's 65536 turns off glibc's adaptive mmap threshold: ~38 000 page faults and
      # ~25 % more CPU per bag
      MALLOC_TRIM_THRESHOLD_: null
  admin:
    tick:
      interval: 1s
    system-monitor:
      interval: 2s
  worker:
    memory:
      monitor-interval: 500ms
    profile:
      enabled: false
