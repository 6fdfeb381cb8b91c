"""One commissioning pipeline over two sources of samples: a cell taught and calibrated from its
simulation, and from recordings of that same simulation (the runs' recording.csv files), comes
to the same reference and the same thresholds (profile included), since both sources go through
the same steps (harness.commission.steps.pipeline) and the same calibration rule; the CLI takes either
source with the same commands."""
import json

import numpy as np
import pytest

from harness import cli
from harness.commission.steps import from_simulation as workflow
from harness.commission.steps.pipeline import calibrate, monitor, replay_recording, teach
from harness.commission.logs.recording import read_recording, write_recording
from harness.commission.cell.scenario import parse_scenario
from harness.commission.steps.sources import Recordings, SimulatedCell
from harness.detect.profile import read_profile
from harness.detect.reference import read_reference

from test_workflow import SMALL

PROFILED = SMALL.replace("[calibrate]\nruns = 3", "[calibrate]\nruns = 3\nprofile = true")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The cell taught and calibrated from its simulation, each co-simulated run's record kept (as
    monitor writes a run: recording.csv) to commission the cell again from those recordings."""
    out = tmp_path_factory.mktemp("simulated")
    scenario = parse_scenario(PROFILED, str(out / "cell.toml"))
    seen = []
    real_run_cell = workflow.run_cell

    def recording_run_cell(*args, **kwargs):
        seen.append(rec := real_run_cell(*args, **kwargs))
        return rec
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(workflow, "run_cell", recording_run_cell)
        reference = teach(SimulatedCell(scenario), out)
        calibration = calibrate(scenario, reference, out)
    assert len(seen) == 1 + scenario.calibrate_runs
    logs = [write_recording(out / f"run{i}.csv", rec) for i, rec in enumerate(seen)]
    return scenario, reference, calibration, out, logs


def test_a_reference_taught_from_recordings_of_the_simulated_teach_is_the_simulated_one(simulated, tmp_path):
    scenario, reference, _, _, [teach_log, *_] = simulated
    taught = teach(Recordings(scenario, [teach_log]), tmp_path)
    for simulated_samples, recorded_samples in zip(read_reference(reference), read_reference(taught)):
        np.testing.assert_array_equal(recorded_samples, simulated_samples)


def test_thresholds_calibrated_on_recordings_of_the_simulated_runs_are_the_simulated_ones(simulated, tmp_path):
    """The same nominal runs, co-simulated or read back from their recordings and replayed through
    the detector FMU, give the same costs, and the one rule the same thresholds, force threshold,
    profile and false-alarm estimate; only the method's name says the runs were recordings."""
    scenario, reference, calibration, out, [_, *calibration_logs] = simulated
    recorded = calibrate(Recordings(scenario, calibration_logs), reference, tmp_path)
    np.testing.assert_array_equal(recorded.peak_costs, calibration.peak_costs)
    assert recorded.thresholds == calibration.thresholds and recorded.force_threshold == calibration.force_threshold
    assert recorded.monitored == calibration.monitored and recorded.advice == calibration.advice
    # the recordings' step is their times' median difference, the cell's step to rounding
    assert recorded.window == calibration.window and recorded.sample_step == pytest.approx(calibration.sample_step,
                                                                                           rel=1e-12)
    assert recorded.reference_sha256 == calibration.reference_sha256
    rates = recorded.false_alarm_rate, calibration.false_alarm_rate
    assert [(r.samples, r.cycles, r.cycles_upper_95) for r in rates] == [(r.samples, r.cycles, r.cycles_upper_95)
                                                                        for r in rates[::-1]]
    assert [r.method for r in rates] == ["leave one recording out", "leave one run out"]
    assert recorded.profile and calibration.profile
    simulated_profile, recorded_profile = (read_profile(p, 6) for p in (calibration.profile, recorded.profile))
    np.testing.assert_array_equal(recorded_profile.joints, simulated_profile.joints)
    np.testing.assert_array_equal(recorded_profile.force, simulated_profile.force)
    written = json.loads((tmp_path / "thresholds.json").read_text())
    assert written["recordings"] == [f"../{out.name}/run{i}.csv" for i in range(1, len(calibration_logs) + 1)]


def test_monitor_of_a_recording_is_its_replay(simulated, tmp_path):
    """monitor takes a recording as its source and replays it, as replay_recording does."""
    scenario, reference, calibration, _, logs = simulated
    run = monitor(Recordings(scenario, [logs[1]]), reference, calibration, tmp_path / "monitored")
    replayed = replay_recording(logs[1], scenario, reference, calibration, tmp_path / "replayed")
    for name in ("cost", "alarm", "matchEnd"):
        np.testing.assert_array_equal(run.recording.joints(f"joint[k].{name}"),
                                      replayed.run.recording.joints(f"joint[k].{name}"))
    assert read_recording(tmp_path / "monitored" / "recording.csv").extra.keys() == \
        read_recording(tmp_path / "replayed" / "recording.csv").extra.keys()
    with pytest.raises(ValueError, match="replay takes one recording, or one segment of it: 2 recordings"):
        monitor(Recordings(scenario, logs[1:3]), reference, calibration, tmp_path / "two")


def test_the_cli_calibrates_a_cell_with_a_task_from_its_recordings_as_from_its_simulation(simulated, tmp_path, capsys):
    """calibrate --recording on a cell that has a [task] takes the recordings, not its simulation,
    and prints the thresholds the simulated calibration printed."""
    scenario, reference, calibration, _, [_, *calibration_logs] = simulated
    cell = tmp_path / "cell.toml"
    cell.write_text(PROFILED)
    code = cli.main(["calibrate", str(cell), "--reference", str(reference), "--recording",
                     *map(str, calibration_logs), "--out", str(tmp_path / "out")])
    printed, err = capsys.readouterr()
    assert code == 0, err
    assert f"thresholds: {calibration.thresholds_text()}" in printed.splitlines()
    assert "(leave one recording out)" in printed
