"""A cell as its file describes it: the scenario (scenario.py, the built-in cells in scenarios/), its
robot (robot_table.py), its program (scenario_program.py) and its FMUs ready to run (cell_fmus.py)."""
