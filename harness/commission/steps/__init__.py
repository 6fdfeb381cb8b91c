"""The commissioning steps (pipeline.py: teach, calibrate, monitor, replay) over their sources of
samples (sources.py; from_simulation.py, from_recordings.py), the calibration rule
(calibration.py) and the thresholds file (thresholds_file.py), the reference check
(reference_check.py), packaging (export.py), identify-dh (identify_dh.py), every step in one go
(commission_cell.py) and the demo (demo.py)."""
