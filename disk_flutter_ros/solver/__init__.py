"""The spinning guided disk: model, physics and the flutter map (numpy/scipy only).

Model (what the disk is):
  model.py        the frozen, validated disk model (geometry, material, guides, loads)
  diskfile.py     disk files (TOML) and command-line overrides
  checks.py       the field checks the model's dataclasses share
Physics (how it vibrates):
  basis.py        free-free annular plate modes, the Galerkin basis
  stress.py       in-plane stresses: centrifugal and edge loads (Lame solutions)
  prestress.py    thermal and roll-tensioning eigenstrain stresses
  system.py       the modal matrices of the spinning guided disk
  eigen.py        eigenvalues at one speed, with wave labels
  tracking.py     branches across a speed sweep (Campbell diagram)
  critical.py     critical speeds and the interlacing bound
  zones.py        flutter and divergence zones, found exhaustively
  sensitivity.py  sensitivities to edge loads, and the loads' rate of work
  calibration.py  fitting model parameters to measured peaks
Analysis and results:
  analysis.py     compute_map: the whole analysis of one disk -> FlutterMap
  flutter_map.py  FlutterMap, the versioned JSON artefact everything else queries
  convergence.py  how converged a map is (a richer basis checked)
  cost.py         what a map costs, bounded before it is computed
  resolve.py      the one map resolver (a map file checked against the disk, or computed)
  summary.py      the map in words
"""
