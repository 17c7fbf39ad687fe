"""The whole mill: many bags from many saws analysed on Dask distributed.

``discover`` finds the bags and tells each one's saw and shift, ``task`` is the pure
per-bag job (the same replay and Monitor as ``disk-flutter replay``), ``trend`` follows the
measured mode frequencies of each saw over its shifts, ``driver`` runs the jobs on a Dask
cluster (a LocalCluster of worker processes, or an existing scheduler), ``report`` writes
the fleet report (HTML, JSON, CSV). Only ``driver`` imports dask.
"""

from .discover import BagInfo, bag_info, find_bags
from .task import analyse_bag, result_path
from .trend import saw_trends

__all__ = ["BagInfo", "analyse_bag", "bag_info", "find_bags", "result_path", "saw_trends"]
