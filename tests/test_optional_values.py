"""Values that may be None, where the type check (mypy's strict optional, `python -m mypy`) found them
used as if they were not: each now a ValueError that says what is missing, not a TypeError or
AttributeError from inside. The command line refuses these cases before it gets here (a cell without
a [task] is told to give --recording); the Python API did not."""
import numpy as np
import pytest

from harness.commission.cell.scenario_program import build_program, program_duration, varied_timing
from harness.commission.cell.robot_table import RobotSpec, robot_from_spec
from harness.commission.cell.scenario import parse_scenario
from harness.commission.steps.calibration import _profile_rule, thresholds_from_costs
from harness.commission.steps.pipeline import calibrate
from harness.detect.reference import write_reference

NO_TASK = "this cell has no \\[task\\], so it has no program to simulate"


@pytest.fixture
def logs_only_cell(tmp_path):
    """A cell commissioned from its robot's logs only: no [task], so no program (scenario.targets is None)."""
    path = tmp_path / "cell.toml"
    path.write_text('[cell]\nrobot = "vp6242"\n[recording]\npreset = "ur-csv"\n[detector]\nwindow = 40\n')
    cell = parse_scenario(path.read_text(), str(path))
    assert cell.targets is None
    return cell


def test_calibrate_a_cell_without_a_task_is_refused_by_name(logs_only_cell, tmp_path):
    reference = write_reference(tmp_path / "reference.csv", np.zeros((50, 6)), np.zeros((50, 6)))
    with pytest.raises(ValueError, match=f"cell.toml: {NO_TASK}"):
        calibrate(logs_only_cell, reference, tmp_path / "out")


@pytest.mark.parametrize("use", [lambda s: varied_timing(s, np.random.default_rng(0)), program_duration, build_program],
                         ids=["varied_timing", "program_duration", "build_program"])
def test_a_program_of_a_cell_without_a_task_is_refused_by_name(logs_only_cell, use):
    with pytest.raises(ValueError, match=NO_TASK):
        use(logs_only_cell)


def test_given_targets_make_a_program_without_a_task(logs_only_cell):
    """Targets given to a cell without a [task] still make a program (as calibrate gives varied ones):
    home, the pick, the place, home for one place."""
    move_times, dwells = varied_timing(logs_only_cell, np.random.default_rng(0), [[0.5, 0.5, 1.0, 0.0, 0.5, 0.0]])
    assert len(move_times) == len(dwells) == 3


def test_a_robot_spec_that_names_no_arm_is_refused():
    with pytest.raises(ValueError, match="names a built-in robot, a URDF or a DH table; this one none"):
        robot_from_spec(RobotSpec())


def test_a_threshold_profile_rule_needs_the_runs_matched_ends():
    rng = np.random.default_rng(0)
    runs = [rng.uniform(0, 1, (30, 2)) for _ in range(3)]
    ends = [np.repeat(np.arange(30)[:, None], 2, axis=1) for _ in runs]    # (samples, channels)
    rule = _profile_rule(40, 10, 2, 2.0, np.ones(2, bool), runs, ends)
    thresholds_from_costs(runs, np.ones(2, bool), 2.0, ends, rule)          # with them: a profile per run left out
    with pytest.raises(ValueError, match="a profile rule needs each run's matched ends"):
        thresholds_from_costs(runs, np.ones(2, bool), 2.0, None, rule)
