"""kamdtw-fmu harness."""
