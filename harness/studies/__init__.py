"""Studies measured with the commissioning steps, beside the benchmarks: how many calibration runs
and which thresholds (calibration_study.py), identify-dh against the true arms
(identification_study.py)."""
