"""A controller's logs of one program hold start and stop transients of another size and sign in
every run (the drives enabling, the brakes engaging, where the arm stands still at the log's start
and end). Through the CLI with the cells' defaults, as the README's "From your robot's logs" runs
it with [recording] still_ends = "held", on four such runs
(harness.commission.steps.example_logs.write_transient_runs): in every split
(teach on one, calibrate on two others, replay the fourth) the held-out nominal run raises no alarm,
and the bump of a run with transients is still found. Oracle: the runs are nominal, and the bump's
known interval (events.csv)."""
import itertools
from dataclasses import replace

import numpy as np
import pytest

from harness import cli
from harness.commission.logs.recording import read_recording
from harness.commission.logs.recording_layout import preset
from harness.commission.steps.example_logs import write_transient_runs
from harness.commission.steps.from_recordings import load_recording, still_ends, with_still_ends_held
from harness.commission.cell.scenario import parse_scenario

pytestmark = pytest.mark.filterwarnings("ignore:.*logged twice")     # the logs' duplicated samples

# (start, stop) x rated per run: a held-out run's larger than both calibration runs' in some splits
TRANSIENTS = [(0.01, 0.05), (0.05, 0.02), (0.03, 0.01), (0.05, 0.04)]


HELD = 'preset = "ur-csv"\nstill_ends = "held"'


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("transient-runs")
    made = write_transient_runs(folder, TRANSIENTS, seed=3)
    text = made.cell.read_text()
    assert 'preset = "ur-csv"' in text
    made.cell.write_text(text.replace('preset = "ur-csv"', HELD, 1))
    return folder, made


def cli_quiet(*argv) -> None:
    assert cli.main(["-q", *map(str, argv)]) == 0


def alarm_samples(recording) -> int:
    return int(np.count_nonzero(read_recording(recording).extra["alarm"] > 0))


def test_no_split_of_runs_with_start_and_stop_transients_false_alarms(runs, capsys):
    folder, made = runs
    names = [f"run{i}" for i in range(len(TRANSIENTS))]
    false_alarms = {}
    for teach in names:
        cell = folder / f"cell-{teach}"
        cli_quiet("teach", made.cell, "--recording", made.logs[teach], "--out", cell)
        others = [n for n in names if n != teach]
        for calibrate in itertools.combinations(others, 2):
            [held_out] = [n for n in others if n not in calibrate]
            out = cell / "-".join(calibrate)
            cli_quiet("calibrate", made.cell, "--reference", cell / "reference.csv", "--recording",
                      *(made.logs[n] for n in calibrate), "--out", out)
            cli_quiet("replay", made.logs[held_out], made.cell, "--reference", cell / "reference.csv",
                      "--thresholds", out / "thresholds.json", "--out", out / held_out)
            false_alarms[teach, calibrate, held_out] = alarm_samples(out / held_out / "recording.csv")
    with capsys.disabled():
        print(f"\n{len(false_alarms)} splits of 4 runs with start/stop transients: "
              f"{sum(false_alarms.values())} false-alarm samples, {sum(v > 0 for v in false_alarms.values())} splits")
    assert len(false_alarms) == 12
    assert not any(false_alarms.values()), {k: v for k, v in false_alarms.items() if v}


def test_the_bump_of_a_run_with_transients_is_found(runs, capsys):
    folder, made = runs
    cell = folder / "cell-bump"
    cli_quiet("teach", made.cell, "--recording", made.logs["run0"], "--out", cell)
    cli_quiet("calibrate", made.cell, "--reference", cell / "reference.csv", "--recording", made.logs["run1"],
              made.logs["run2"], "--out", cell)
    capsys.readouterr()
    assert cli.main(["replay", str(made.logs["bump"]), str(made.cell), "--reference", str(cell / "reference.csv"),
                     "--thresholds", str(cell / "thresholds.json"), "--events", str(made.events),
                     "--out", str(cell / "bump")]) == 0
    assert "events: 1 of 1 detected, 0 false-alarm samples outside them" in capsys.readouterr().out


def test_the_deviation_is_held_only_where_the_arm_stands_still_at_the_ends(runs):
    folder, made = runs
    scenario = parse_scenario(made.cell.read_text(), str(made.cell))
    layout = replace(preset("ur-csv"), still_ends="held")
    held = with_still_ends_held(load_recording(made.logs["run3"], scenario, layout), layout)
    lead, trail = still_ends(held, layout)
    assert 0 < lead < trail < len(held.time)
    assert np.any(np.abs(held.qd[lead]) >= 0.01) and np.all(np.abs(held.qd[:lead]) < 0.01)
    deviation = held.tau - held.tau_nominal
    for part in (slice(0, lead), slice(trail, None)):       # flat at the stand-stills' level
        assert np.ptp(deviation[part], axis=0).max() < 1e-12
    # where the arm moves: the nominal as logged (the target current column)
    logged = np.loadtxt(made.logs["run3"], delimiter=",")
    assert np.array_equal(held.tau_nominal[lead:trail], logged[held.lines[lead:trail] - 1, 19:25])
    assert np.array_equal(held.tau, logged[held.lines - 1, 13:19])              # the measured, as logged


def test_a_log_that_never_moves_is_left_as_it_is(runs):
    folder, made = runs
    scenario = parse_scenario(made.cell.read_text(), str(made.cell))
    layout = replace(preset("ur-csv"), still_ends="held")
    rec = load_recording(made.logs["run0"], scenario, layout)
    still = rec.segment(None, float(rec.time[20]))          # the stand-still before the arm moves
    nominal = still.tau_nominal.copy()
    assert still_ends(still, layout) == (0, len(still.time))
    assert np.array_equal(with_still_ends_held(still, layout).tau_nominal, nominal)
