"""Commissioning from recordings: logs co-simulated with the robot FMU, written out in each preset's
real layout (our CSV, UR's header-less CSV, an RTDE record.py log), then teach -> calibrate ->
replay with known events through the CLI, with no [task] program; the errors a user gets for bad
logs; the nominal torque from the robot's model against the robot FMU's own."""
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from harness import cli
from harness.commission.cell.cell_fmus import make_cell, run_cell
from harness.commission.steps.from_recordings import read_events
from harness.commission.cell.scenario_program import anomaly_intervals, build_program, varied_timing
from harness.commission.logs.recording import RecordingError, read_recording, write_recording
from harness.fmi.record import RunRecord
from harness.commission.logs.recording_layout import read_log
from harness.commission.reports.report_contents import GRACE
from harness.commission.cell.scenario import ScenarioError, parse_scenario
from harness.commission.steps.sources import nominal_scenario

SOURCE = textwrap.dedent("""
    name = "recorded cell"
    [cell]
    robot = "vp6242"
    noise = 0.05
    [task]
    kind = "load-manipulation"
    pick = [0.0, 0.9, 0.6, 0.0, 0.9, 0.0]
    places = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0]]
    [[anomaly]]
    kind = "collision"
    time = 1.2
    duration = 0.2
    force = [0.0, 60.0, 0.0]
    link = 3
    point = [0.0, 0.0, 0.1]
""")
UR_CSV_T0 = 3047.8161      # a UR log's clock does not start at zero
RTDE_T0 = 4029.539
REAL_RTDE = Path("/work/shared/recordings/ur5e-rtde-record.csv")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The robot FMU's signals: one nominal run to teach on, three varied nominal runs to calibrate
    on, one with a collision; and the collision's interval."""
    work = tmp_path_factory.mktemp("recorded")
    scenario = parse_scenario(SOURCE, "recorded.toml")
    cell = make_cell(scenario, work)
    rng = np.random.default_rng(5)
    nominal = nominal_scenario(scenario)
    out = {"teach": run_cell(cell, build_program(nominal)[0], seed=11, label="teach")}
    for i in range(3):
        varied = scenario.targets + rng.uniform(-0.05, 0.05, scenario.targets.shape)
        out[f"nominal{i + 1}"] = run_cell(cell, build_program(nominal, varied, varied_timing(scenario, rng))[0],
                                          seed=20 + i, label="nominal")
    program, anomalies = build_program(scenario)
    out["collision"] = run_cell(cell, program, anomalies, seed=30, label="collision")
    return out, anomaly_intervals(scenario, program), cell.robot


def amperes(robot, torque):
    return torque / (robot.drive.torque_constant * robot.drive.gear)


def write_ur_csv(path, rec, robot, t0=UR_CSV_T0, every=1):
    """UR's header-less CSV: time, q1..6, qd1..6, current1..6, target current1..6, target moment1..6."""
    q, qd, tau, nominal = (rec.joints(f"joint[k].{v}") for v in ("q", "qd", "tau", "tauNominal"))
    table = np.column_stack([t0 + rec["time"], q, qd, amperes(robot, tau), amperes(robot, nominal), nominal])[::every]
    path.write_text("".join(",".join(repr(float(v)) for v in row) + "\n" for row in table))
    return path


def write_rtde(path, rec, robot, t0=RTDE_T0):
    """An RTDE record.py log: a header line of the recipe's names, space-separated."""
    names = ["timestamp"] + [f"{f}_{k}" for f in ("target_q", "actual_q", "actual_qd", "actual_current",
                                                   "target_current", "target_moment") for k in range(6)] + ["robot_mode"]
    q_ref, q, qd, tau, nominal = (rec.joints(f"joint[k].{v}") for v in ("qRef", "q", "qd", "tau", "tauNominal"))
    table = np.column_stack([t0 + rec["time"], q_ref, q, qd, amperes(robot, tau), amperes(robot, nominal), nominal,
                             np.full(len(rec["time"]), 7.0)])
    path.write_text(" ".join(names) + "\n" + "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in table))
    return path


WRITERS = {"kamdtw": (lambda p, rec, robot: write_recording(p, rec), 0.0),
           "ur-csv": (write_ur_csv, UR_CSV_T0), "rtde": (write_rtde, RTDE_T0)}


def replay_only_cell(path, preset):
    """A cell that has no [task]: its logs' layout, its detector (the window in seconds)."""
    path.write_text(textwrap.dedent(f"""
        name = "from logs"
        [cell]
        robot = "vp6242"
        [detector]
        window = "0.32 s"     # 40 samples at the logs' 8 ms
        [recording]
        preset = "{preset}"
    """))
    return path


def kamdtw(*argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    return out, err


@pytest.mark.parametrize("preset", list(WRITERS))
def test_teach_calibrate_replay_from_logs_through_the_cli(runs, preset, tmp_path, capsys):
    recs, [(start, end, label)], robot = runs
    write, t0 = WRITERS[preset]
    logs = {name: write(tmp_path / f"{name}.log", rec, robot) for name, rec in recs.items()}
    cell = replay_only_cell(tmp_path / "cell.toml", preset)
    events = tmp_path / "events.csv"
    events.write_text(f"start,end,label\n{t0 + start!r},{t0 + end!r},{label}\n")
    out_dir = tmp_path / "commissioned"

    kamdtw("teach", cell, "--recording", logs["teach"], "--out", out_dir, capsys=capsys)
    head = (out_dir / "reference.csv").read_text().splitlines()[:4]
    assert "# sample step: 0.008 s (125 Hz)" in head
    assert f"# unit: {'N·m' if preset == 'kamdtw' else 'A'}" in head
    kamdtw("calibrate", cell, "--reference", out_dir / "reference.csv", "--recording",
           logs["nominal1"], logs["nominal2"], logs["nominal3"], "--out", out_dir, capsys=capsys)
    printed, warned = kamdtw("replay", logs["collision"], cell, "--reference", out_dir / "reference.csv",
                             "--thresholds", out_dir / "thresholds.json", "--events", events,
                             "--out", out_dir / "replay", capsys=capsys)
    assert "events: 1 of 1 detected, 0 false-alarm samples outside them" in printed, printed
    assert "warning" not in warned
    # every signal, one row per sample of the log, at the log's own times
    replayed = read_recording(out_dir / "replay" / "recording.csv")
    np.testing.assert_allclose(replayed.time, t0 + recs["collision"]["time"], rtol=0, atol=1e-9)
    assert {"joint[1].cost", "joint[6].alarm", "alarm", "ready", "harness.line"} <= set(replayed.extra)
    hits = replayed.time[replayed.extra["alarm"] > 0]
    assert hits.min() >= t0 + start and hits.max() <= t0 + end + 0.5


@pytest.fixture(scope="module")
def commissioned(runs, tmp_path_factory):
    """The runs as our CSV logs, and a cell (window in seconds, no [task]) taught on one of them and
    calibrated on the three nominal ones through the CLI: (logs, cell file, cell folder)."""
    recs, _, _ = runs
    work = tmp_path_factory.mktemp("commissioned")
    logs = {name: write_recording(work / f"{name}.csv", rec) for name, rec in recs.items()}
    cell = replay_only_cell(work / "cell.toml", "kamdtw")
    out_dir = work / "cell"
    for argv in (["teach", cell, "--recording", logs["teach"], "--out", out_dir],
                 ["calibrate", cell, "--reference", out_dir / "reference.csv", "--recording", logs["nominal1"],
                  logs["nominal2"], logs["nominal3"], "--out", out_dir]):
        assert cli.main(["-q", *map(str, argv)]) == 0
    return logs, cell, out_dir


def replay_through_the_cli(commissioned, out, capsys, *options):
    """kamdtw replay of the collision log on the commissioned cell: (printed, summary.txt, recording.csv)."""
    logs, cell, cell_dir = commissioned
    printed, _ = kamdtw("replay", logs["collision"], cell, "--reference", cell_dir / "reference.csv", "--thresholds",
                        cell_dir / "thresholds.json", "--out", out, *options, capsys=capsys)
    return printed, (out / "summary.txt").read_text(), read_recording(out / "recording.csv")


FORCE_COLUMNS = {"force.estimate", "force.cost", "force.matchStart", "force.matchEnd", "force.alarm", "force.scaled"}


def test_the_summary_shows_the_task_force_channel_and_calls_alarms_without_events_alarms(commissioned, tmp_path,
                                                                                          capsys):
    """The collision alarms the task force's channel (lever mode residual) too: summary.txt, the
    printed summary and report.html list it beside the joints with its threshold, highest cost and
    alarm samples as recording.csv has them; without --events nothing says which alarms are false,
    so they are "alarms". recording.csv names the channel's columns as the FMU does, as monitor's
    (the co-simulated log) does."""
    import html
    import json
    logs, _, cell_dir = commissioned
    printed, summary, replayed = replay_through_the_cli(commissioned, tmp_path / "replay", capsys)
    assert FORCE_COLUMNS <= set(replayed.extra)
    assert {c for c in replayed.extra if c.startswith("force")} == FORCE_COLUMNS
    assert {c for c in read_recording(logs["collision"]).extra if c.lower().startswith("force")} == FORCE_COLUMNS
    force_alarms = int((replayed.extra["force.alarm"] > 0).sum())
    row = re.search(r"^force +([\d.]+) +([\d.]+) +(\d+) +(\S+)( s)?$", summary, re.M)
    assert row, summary
    assert float(row[1]) == pytest.approx(json.loads((cell_dir / "thresholds.json").read_text())["force_threshold"],
                                          abs=5e-4)
    assert float(row[2]) == pytest.approx(replayed.extra["force.cost"].max(), abs=5e-4) and float(row[2]) > 0
    assert int(row[3]) == force_alarms
    if force_alarms:
        assert float(row[4]) == pytest.approx(replayed.time[replayed.extra["force.alarm"] > 0][0], abs=5e-4)
    alarms = replayed.extra["alarm"] > 0
    assert summary.splitlines()[-1] == f"alarms: {int(alarms.sum())} samples, first at {replayed.time[alarms][0]:.3f} s"
    assert "false alarm" not in summary and summary in printed
    assert html.escape(summary) in (tmp_path / "replay" / "report.html").read_text()


def test_an_event_starting_at_an_alarm_sample_is_detected_after_0_ms_on_the_channels_alarming_there(
        commissioned, tmp_path, capsys):
    """An alarm at the very sample an event starts detects it, with a delay of 0 (it was a false
    alarm, and the event detected one sample later); the detection names the joints and the task
    force's channel that alarm there. With events, the alarms outside them are false alarms."""
    _, _, replayed = replay_through_the_cli(commissioned, tmp_path / "plain", capsys)
    force = replayed.extra["force.alarm"] > 0
    alarm = np.column_stack([replayed.extra[f"joint[{k}].alarm"] for k in range(1, 7)]) > 0
    # the event starts at a sample where the task force and joints alarm, after others that alarm
    # (false alarms, then, as the event has not begun)
    both = np.flatnonzero(force & alarm.any(axis=1))
    first = int(both[len(both) // 2])
    assert (replayed.extra["alarm"][:first] > 0).any()
    start = float(replayed.time[first])
    events = tmp_path / "events.csv"
    events.write_text(f"start,end,label\n{start!r},{start + 0.1!r},pushed\n")
    printed, summary, _ = replay_through_the_cli(commissioned, tmp_path / "scored", capsys, "--events", events)
    joints = [k + 1 for k in range(6) if alarm[first, k]]
    assert joints, "the joints alarm there too"
    assert f"pushed at {start:.3f} s: detected after 0 ms on joints {joints} and the task force" in summary, summary
    outside = (replayed.extra["alarm"] > 0) & ((replayed.time < start) | (replayed.time > start + 0.1 + GRACE))
    assert f"events: 1 of 1 detected, {int(outside.sum())} false-alarm samples outside them" in printed
    assert summary.splitlines()[-1].startswith(f"false alarms: {int(outside.sum())} samples")
    assert outside.any()


def shifted_copy(log, path, seconds):
    """The log's samples with its clock moved on: another file, the same run."""
    rec = read_recording(log)
    return write_recording(path, RunRecord.of(rec.time + seconds, {"joint[k].q": rec.q, "joint[k].tau": rec.tau,
                                                                    "joint[k].tauNominal": rec.tau_nominal}))


@pytest.mark.parametrize("second,message", [
    (lambda logs, tmp: logs["nominal1"], "calibration recordings: '{first}' is given twice"),
    (lambda logs, tmp: (tmp / "link.csv").symlink_to(logs["nominal1"]) or tmp / "link.csv",
     "calibration recordings: '{first}' and '{second}' are one file"),
    (lambda logs, tmp: shifted_copy(logs["nominal1"], tmp / "copy.csv", 100.0),
     "calibration recordings '{first}' and '{second}' hold the same samples (q, measured and nominal; one run's log "
     "twice)"),
])
def test_calibrate_refuses_a_run_given_twice(commissioned, tmp_path, capsys, second, message):
    """One run twice (the same file, a link to it, a copy with another clock) would count as two: the
    thresholds and the leave-one-out estimate would say what the runs do not. Refused before anything
    is written, naming the files."""
    logs, cell, cell_dir = commissioned
    twice = second(logs, tmp_path)
    code = cli.main(["-q", "calibrate", str(cell), "--reference", str(cell_dir / "reference.csv"), "--recording",
                     str(logs["nominal1"]), str(twice), str(logs["nominal2"]), "--out", str(tmp_path / "cell")])
    assert code == 1
    [line] = capsys.readouterr().err.splitlines()
    assert line == (f"kamdtw calibrate: error: {message.format(first=logs['nominal1'], second=twice)}: calibration "
                    "needs each nominal run once (each is left out in turn to estimate the false alarms)")
    assert not (tmp_path / "cell").exists()


@pytest.mark.parametrize("others", [["teach"], ["nominal1"], ["nominal1", "nominal2"]], ids=str)
def test_calibrate_refuses_the_log_the_reference_was_taught_from(commissioned, tmp_path, capsys, others):
    """The teach log matched against its own samples shows none of the variation between runs (with
    force_mode "fixed" every cost is 0: the log and a copy of it set every threshold to 0, every
    channel off, and exited 0); beside other runs it counts as one that hardly alarms. An error
    naming it and why."""
    logs, cell, cell_dir = commissioned
    taught = shifted_copy(logs["teach"], tmp_path / "teach-copy.csv", 0.0)
    recordings = [taught] + [logs[name] for name in others]
    code = cli.main(["-q", "calibrate", str(cell), "--reference", str(cell_dir / "reference.csv"), "--recording",
                     *map(str, recordings), "--out", str(tmp_path / "cell")])
    assert code == 1
    [line] = capsys.readouterr().err.splitlines()
    if others == ["teach"]:         # its copy: the same samples, named first
        assert "hold the same samples" in line
        return
    assert line == (f"kamdtw calibrate: error: calibration recording '{taught}' holds every sample of the reference "
                    f"'{cell_dir / 'reference.csv'}': it is the log the reference was taught from, and against its own "
                    "samples it shows none of the variation between nominal runs the thresholds are for (with "
                    "force_mode \"fixed\" every cost is 0: thresholds of 0, every channel off): calibrate on nominal "
                    "runs other than the taught one")
    assert not (tmp_path / "cell").exists()


def test_uneven_sampling_of_another_rate_is_stepped_as_it_is_and_warned_of(runs, tmp_path, capsys):
    """A log at half the reference's rate, its clock jittering: each sample is stepped with its own
    step, and the rate mismatch is warned of."""
    recs, _, robot = runs
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    kamdtw("teach", cell, "--recording", write_ur_csv(tmp_path / "teach.csv", recs["teach"], robot),
           "--out", tmp_path, capsys=capsys)
    thresholds = tmp_path / "thresholds.json"
    thresholds.write_text('{"thresholds": [1, 1, 1, 1, 1, 1], "force_threshold": 1}')
    rec = recs["nominal1"].copy()
    rec.time = rec.time + np.random.default_rng(3).uniform(-0.001, 0.001, len(rec.time))
    slow = write_ur_csv(tmp_path / "slow.csv", rec, robot, every=2)       # 62.5 Hz
    _, warned = kamdtw("replay", slow, cell, "--reference", tmp_path / "reference.csv", "--thresholds", thresholds,
                       "--out", tmp_path / "slow", capsys=capsys)
    assert "warning: the reference" in warned and "taught at 125 Hz (step 0.008 s)" in warned, warned
    assert re.search(r"sampled at 62\.\d* Hz \(step 0\.01[56]\d* s\)", warned), warned
    replayed = read_recording(tmp_path / "slow" / "recording.csv")
    np.testing.assert_allclose(np.diff(replayed.extra["harness.fmuTime"]), np.diff(rec["time"][::2]), rtol=0, atol=1e-9)


def test_a_reference_in_another_unit_is_warned_of(tmp_path):
    """A simulated reference is in N·m; currents replayed against it are not comparable."""
    from harness.commission.logs.recording_layout import mismatches, reference_comment
    from harness.detect.reference import write_reference
    reference = write_reference(tmp_path / "reference.csv", np.zeros((3, 6)), np.zeros((3, 6)),
                                reference_comment(0.008, "N·m", "simulated"))
    [message] = mismatches(reference, 0.008, "A", "the recording 'ur.csv'")
    assert "holds deviations in N·m, the recording 'ur.csv' in A" in message
    assert mismatches(reference, 0.00801, "Nm", "the recording") == []


def test_a_composite_reference_from_segments(runs, tmp_path, capsys):
    recs, _, robot = runs
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    cell.write_text(cell.read_text().replace("[detector]\n", "[detector]\ndeviation_filter = \"none\"\n"))
    log = write_ur_csv(tmp_path / "teach.csv", recs["teach"], robot)
    t = UR_CSV_T0 + recs["teach"]["time"]
    kamdtw("teach", cell, "--recording", log, "--from", t[10], "--to", t[109], "--from", t[300], "--to", t[399],
           "--out", tmp_path, capsys=capsys)
    from harness.detect.reference import read_reference
    q, deviation = read_reference(tmp_path / "reference.csv")
    taught = recs["teach"]
    expected = np.r_[taught.joints("joint[k].q")[10:110], taught.joints("joint[k].q")[300:400]]
    np.testing.assert_array_equal(q, expected)
    recorded = taught.joints("joint[k].tau") - taught.joints("joint[k].tauNominal")
    np.testing.assert_allclose(deviation[:100], amperes(robot, recorded)[10:110], rtol=1e-12, atol=1e-12)
    # with deviation_filter "median3" (each deviation's median; the default takes each channel's) each
    # segment holds its deviations as the detector takes them: each sample's median with the two before
    # it in the segment, the first standing in before it,
    # and the q its levers are taken at, the sample before's (the segment's first for its first)
    filtered = tmp_path / "filtered.toml"
    filtered.write_text(cell.read_text().replace('deviation_filter = "none"', 'deviation_filter = "median3"'))
    kamdtw("teach", filtered, "--recording", log, "--from", t[10], "--to", t[109], "--from", t[300], "--to", t[399],
           "--out", tmp_path / "filtered", capsys=capsys)
    q, deviation = read_reference(tmp_path / "filtered" / "reference.csv")
    q_log = taught.joints("joint[k].q")
    np.testing.assert_array_equal(q, np.r_[q_log[10:11], q_log[10:109], q_log[300:301], q_log[300:399]])
    for piece, (lo, hi) in zip((deviation[:100], deviation[100:]), ((10, 110), (300, 400))):
        raw = amperes(robot, recorded)[lo:hi]
        padded = np.r_[raw[:1], raw[:1], raw]
        np.testing.assert_allclose(piece, np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0),
                                   rtol=1e-12, atol=1e-12)


def test_a_cell_without_a_task_cannot_simulate(tmp_path, capsys):
    cell = replay_only_cell(tmp_path / "cell.toml", "rtde")
    assert cli.main(["teach", str(cell), "--out", str(tmp_path)]) == 1
    assert "this cell has no [task]: give --recording" in capsys.readouterr().err


def test_nominal_from_the_model_detects_the_collision(runs, tmp_path):
    """nominal = "model" on a log without nominal columns: pinocchio's RNEA on the measured q with
    Savitzky-Golay qd, qdd (their qd against the robot FMU's own), then teach, calibrate and replay."""
    from harness.commission.steps.pipeline import calibrate_from_recordings, replay_recording, teach_from_recordings
    from harness.commission.logs.recording_layout import derivatives
    recs, [event], robot = runs
    cell = parse_scenario('[cell]\nrobot = "vp6242"\n[detector]\nwindow = 40\n[recording]\nnominal = "model"\n',
                          "model.toml")
    logs = {}
    header = ",".join(["time"] + [f"q{k}" for k in range(1, 7)] + [f"tau{k}" for k in range(1, 7)])
    for name, rec in recs.items():                    # time, q and measured torque only
        logs[name] = tmp_path / f"{name}.csv"
        np.savetxt(logs[name], np.column_stack([rec["time"], rec.joints("joint[k].q"), rec.joints("joint[k].tau")]),
                   delimiter=",", header=header,
                   comments="", fmt="%.17g")
    log = read_log(logs["nominal1"], cell.recording)
    qd, _, samples = derivatives(log, cell.recording.filter_window)
    assert samples == 7                      # 0.05 s at 8 ms, odd
    truth = recs["nominal1"].joints("joint[k].qd")
    assert np.sqrt(np.mean((qd - truth)[10:-10] ** 2)) < 0.01 * np.sqrt(np.mean(truth ** 2))
    reference = teach_from_recordings(cell, [logs["teach"]], tmp_path / "cell")
    calibration = calibrate_from_recordings(cell, reference, [logs[f"nominal{i}"] for i in (1, 2, 3)], tmp_path / "cell")
    result = replay_recording(logs["collision"], cell, reference, calibration, tmp_path / "replay", [event])
    assert result.events[0]["detected"] and result.false_alarm_samples == 0, (result.events, result.false_alarm_samples)


def test_an_identified_nominal_through_the_cli_detects_the_collision(runs, tmp_path, capsys):
    """nominal = "identified" on UR CSV logs (currents, A; their target current columns unused): teach
    fits the arm's nominal to the teach log and keeps it beside the reference, calibrate and replay take
    the same fit, and the collision is detected with no false alarm."""
    from harness.model.dynamics_fit import read_nominal_fit
    recs, [(start, end, label)], robot = runs
    logs = {name: write_ur_csv(tmp_path / f"{name}.csv", rec, robot) for name, rec in recs.items()}
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    cell.write_text(cell.read_text() + 'nominal = "identified"\n')
    events = tmp_path / "events.csv"
    events.write_text(f"start,end,label\n{UR_CSV_T0 + start!r},{UR_CSV_T0 + end!r},{label}\n")
    out_dir = tmp_path / "cell"
    printed, _ = kamdtw("teach", cell, "--recording", logs["teach"], "--out", out_dir, capsys=capsys)
    fit = read_nominal_fit(out_dir / "reference.nominal.json", "vp6242", 6)
    assert fit.unit == "A" and fit.validation == "5-fold, contiguous blocks"
    assert f"nominal: {out_dir / 'reference.nominal.json'}: {fit.summary()}" in printed
    # the fit explains more of the current than zero does on every joint that carries more than noise
    assert np.all(fit.residual_rms[:5] < 0.75 * fit.signal_rms[:5]), fit.summary()
    kamdtw("calibrate", cell, "--reference", out_dir / "reference.csv", "--recording",
           logs["nominal1"], logs["nominal2"], logs["nominal3"], "--out", out_dir, capsys=capsys)
    printed, warned = kamdtw("replay", logs["collision"], cell, "--reference", out_dir / "reference.csv",
                             "--thresholds", out_dir / "thresholds.json", "--events", events,
                             "--out", out_dir / "replay", capsys=capsys)
    assert "events: 1 of 1 detected, 0 false-alarm samples outside them" in printed, printed
    # replay's nominal is the fit's: the recording's tauNominal is its prediction on the log's q, qd
    replayed = read_recording(out_dir / "replay" / "recording.csv")
    from harness.commission.steps.from_recordings import load_recording
    log = load_recording(logs["collision"], parse_scenario(cell.read_text(), str(cell)), reference=out_dir / "reference.csv")
    np.testing.assert_allclose(replayed.tau_nominal, log.tau_nominal, rtol=0, atol=1e-9)
    (out_dir / "reference.nominal.json").unlink()
    code = cli.main(["replay", str(logs["collision"]), str(cell), "--reference", str(out_dir / "reference.csv"),
                     "--thresholds", str(out_dir / "thresholds.json"), "--out", str(out_dir / "again")])
    assert code != 0
    assert "reference.nominal.json' does not exist: teach with nominal = \"identified\"" in capsys.readouterr().err


@pytest.mark.parametrize("given", ["", 'method = "ka-mdtw"'])
def test_logs_without_a_usable_nominal_are_matched_by_mdtw_unless_the_cell_says_otherwise(runs, tmp_path, capsys,
                                                                                          given):
    """nominal = "zero": the deviation is the signal (deviation rms / signal rms 1): check-reference states
    the verdict, calibrate sets method mdtw where the cell file names no method, says so in
    thresholds.json, and replay takes it back (the FMU's method parameter 1); an explicit ka-mdtw stays,
    with a warning at teach and calibrate."""
    import json
    recs, _, robot = runs
    logs = {name: write_ur_csv(tmp_path / f"{name}.csv", rec, robot) for name, rec in recs.items()}
    cell = tmp_path / "cell.toml"
    cell.write_text(f'[cell]\nrobot = "vp6242"\n[detector]\nwindow = "0.32 s"\n{given}\n[recording]\n'
                    'preset = "ur-csv"\nnominal = "zero"\n')
    out_dir = tmp_path / "cell"
    _, warned = kamdtw("teach", cell, "--recording", logs["teach"], "--out", out_dir, capsys=capsys)
    assert ("method = \"ka-mdtw\" divides the deviation" in warned) == bool(given), warned
    printed, _ = kamdtw("check-reference", cell, "--reference", out_dir / "reference.csv", capsys=capsys)
    assert ("nominal: zero, deviation rms / signal rms 1.000 on the teach logs (usable up to 0.4): not usable: "
            "the default matcher is mdtw") in printed, printed
    _, warned = kamdtw("calibrate", cell, "--reference", out_dir / "reference.csv", "--recording",
                       logs["nominal1"], logs["nominal2"], logs["nominal3"], "--out", out_dir, capsys=capsys)
    assert ("method = \"ka-mdtw\" divides the deviation" in warned) == bool(given), warned
    stated = json.loads((out_dir / "thresholds.json").read_text())["nominal"]
    assert stated["source"] == "zero" and stated["ratio"] == 1.0 and not stated["usable"]
    assert stated["basis"] == "the calibration logs"
    assert stated.get("method") == (None if given else "mdtw")
    kamdtw("replay", logs["collision"], cell, "--reference", out_dir / "reference.csv", "--thresholds",
           out_dir / "thresholds.json", "--out", out_dir / "replay", capsys=capsys)
    replayed = read_recording(out_dir / "replay" / "recording.csv")
    deviation, scaled = (np.column_stack([replayed.extra[f"joint[{k}].{v}"] for k in range(1, 7)])
                         for v in ("deviation", "scaled"))
    # mDTW matches the deviation unscaled: with the default's median of three of each channel, the
    # deviation's median (numpy's, each sample with the two before it)
    padded = np.concatenate([deviation[:1], deviation[:1], deviation])
    median = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
    assert np.array_equal(scaled, median) == (not given)


def write(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


UR_ROWS = ["0.0" + ",0.1" * 30, "0.01" + ",0.1" * 30]


@pytest.mark.parametrize("layout,lines,message", [
    ("ur-csv", UR_ROWS + ["-3047.8161" + ",0.1" * 30],
     "log.csv' line 3, column 1: time '-3047.8161' goes back after '0.01' on line 2"),
    ("ur-csv", UR_ROWS + ["0.02" + ",0.1" * 7 + ",abc" + ",0.1" * 22],
     "log.csv' line 3, column 9: 'abc' is not a number (qd)"),
    ("ur-csv", ["0.0" + ",0.1" * 12] * 2, "line 1: 13 columns, but a file of layout ur-csv has 25 or 31 (no header;"),
    ("rtde", ["timestamp " + " ".join(f"actual_q_{k}" for k in range(6)) + " " +
              " ".join(f"target_moment_{k}" for k in range(6)), "1.0" + " 0" * 12, "1.1" + " 0" * 12],
     "no column 'actual_current_0' for measured (layout rtde: timestamp, actual_q_0..5, actual_current_0..5 "
     "and target_current_0..5 (A)"),
    ("kamdtw", UR_ROWS, "line 1: numbers where a header line is expected (layout kamdtw"),
])
def test_errors_name_the_file_line_column_and_the_text(tmp_path, layout, lines, message):
    path = write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(RecordingError) as info:
        read_log(path, layout)
    assert message in str(info.value)
    assert "np.float" not in str(info.value) and "read_rtde" not in str(info.value)


def test_a_header_less_log_without_a_layout_says_which_to_give(tmp_path, capsys):
    path = write(tmp_path, "\n".join(UR_ROWS) + "\n")
    from harness.commission.logs.recording import read_recording as ours
    with pytest.raises(RecordingError, match="--layout ur-csv") as info:
        ours(path)
    assert "read_rtde" not in str(info.value)


def test_the_real_rtde_log_reads_with_its_own_times():
    if not REAL_RTDE.is_file():
        pytest.skip("the shared UR5e record.py log is not here")
    log = read_log(REAL_RTDE, "rtde")
    assert len(log.time) == 256 and log.unit == "A" and log.layout == "rtde"
    assert log.time_text[0] == "4029.5389999999998" and log.lines[0] == 2
    assert abs(log.step - 0.1) < 1e-9
    np.testing.assert_allclose(log.q[0], [0, -np.pi / 2, 0, -np.pi / 2, 0, 0], atol=1e-4)   # standing still
    with pytest.raises(RecordingError, match="actual_current_as_torque_0"):
        read_log(REAL_RTDE, "rtde-torque")


@pytest.mark.parametrize("table,message", [
    ('preset = "ur"', "line 4: [recording].preset: 'ur' is not one of kamdtw, rtde, rtde-torque, ur-csv"),
    ('preset = "rtde"\nnominal = "model"', "[recording].nominal: \"model\" gives joint torques in N·m, but the "
                                           "measured signal is in A: give measured_scale"),
    ('q = "q"', "[recording].q: a name pattern needs {k}"),
    ('colums = 3', "line 4: [recording].colums: unknown field"),
])
def test_recording_table_errors(table, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(f'[cell]\nrobot = "ur5"\n[recording]\n{table}\n', "cell.toml")
    assert message in str(info.value)


def test_a_layout_not_seen_needs_only_a_cell_file(runs, tmp_path):
    """Semicolons, a header of other names, time in ms, q in degrees, currents scaled to N·m."""
    recs, _, robot = runs
    rec = recs["nominal1"]
    names = ["ms"] + [f"pos{k}" for k in range(1, 7)] + [f"I{k}" for k in range(1, 7)] + [f"Iref{k}" for k in range(1, 7)]
    table = np.column_stack([1000 * rec["time"], np.degrees(rec.joints("joint[k].q")), amperes(robot, rec.joints("joint[k].tau")),
                             amperes(robot, rec.joints("joint[k].tauNominal"))])
    path = write(tmp_path, ";".join(names) + "\n" + "".join(";".join(f"{v:.17g}" for v in row) + "\n" for row in table))
    kt = robot.drive.torque_constant * robot.drive.gear
    cell = parse_scenario(textwrap.dedent(f"""
        [cell]
        robot = "vp6242"
        [recording]
        delimiter = ";"
        time = "ms"
        time_unit = "ms"
        q = "pos{{k}}"
        measured = "I{{k}}"
        nominal = "Iref{{k}}"
        q_scale = {np.pi / 180!r}
        measured_scale = {[float(v) for v in kt]}
        nominal_scale = {[float(v) for v in kt]}
        unit = "N·m"
    """))
    log = read_log(path, cell.recording)
    np.testing.assert_allclose(log.time, rec["time"], atol=1e-12)
    np.testing.assert_allclose(log.q, rec.joints("joint[k].q"), atol=1e-12)
    deviation = rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal")
    np.testing.assert_allclose(log.tau - log.tau_nominal, deviation, atol=1e-9)
    raw = read_log(path, parse_scenario(textwrap.dedent("""
        [recording]
        delimiter = ";"
        time = 1
        time_unit = "ms"
        q = 2
        measured = 8
        nominal = "zero"
        unit = "A"
    """)).recording)                          # mDTW on the raw currents: nothing is subtracted
    np.testing.assert_array_equal(raw.tau_nominal, 0.0)
    np.testing.assert_allclose(raw.tau, amperes(robot, rec.joints("joint[k].tau")), rtol=1e-15)
    assert raw.unit == "A"


def test_events_files_csv_and_toml(tmp_path):
    csv_file = write(tmp_path, "start,end,label\n1.0,1.2,hit\n3,4\n", "events.csv")
    assert read_events(csv_file) == [(1.0, 1.2, "hit"), (3.0, 4.0, "event 2")]
    toml_file = write(tmp_path, '[[event]]\nstart = 1.0\nend = 1.2\nlabel = "hit"\n', "events.toml")
    assert read_events(toml_file) == [(1.0, 1.2, "hit")]
    with pytest.raises(ValueError, match="line 3, column 2 \\(end\\): 'x' is not a number"):
        read_events(write(tmp_path, "start,end\n1,2\n3,x\n", "bad.csv"))


def test_an_events_file_is_read_as_the_other_files_are(tmp_path):
    """float() read '1_0' as 10 in an events file; a FIFO blocked the command."""
    import os
    with pytest.raises(ValueError, match="line 2, column 1 \\(start\\): '1_0' is not a number"):
        read_events(write(tmp_path, "start,end\n1_0,12\n", "underscore.csv"))
    with pytest.raises(ValueError, match="is not text: it holds a NUL byte"):
        read_events(write(tmp_path, "start,end\n1,2\0\n", "nul.csv"))
    os.mkfifo(tmp_path / "pipe.csv")
    with pytest.raises(ValueError, match="it is a FIFO"):
        read_events(tmp_path / "pipe.csv")
    assert read_events(write(tmp_path, "\ufeffstart,end\n1,2\n", "bom.csv")) == [(1.0, 2.0, "event 1")]


def test_the_older_25_column_ur_layout_and_rtde_joint_torques(runs, tmp_path):
    recs, _, robot = runs
    rec = recs["nominal2"]
    full = write_ur_csv(tmp_path / "full.csv", rec, robot)
    older = write(tmp_path, "".join(",".join(line.split(",")[:25]) + "\n" for line in full.read_text().splitlines()),
                  "older.csv")
    log = read_log(older, "ur-csv")
    deviation = rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal")
    np.testing.assert_allclose(log.tau - log.tau_nominal, amperes(robot, deviation), atol=1e-12)
    np.testing.assert_allclose(log.qd, rec.joints("joint[k].qd"), atol=0)
    names = ["timestamp"] + [f"{f}_{k}" for f in ("actual_q", "actual_current_as_torque", "target_moment")
                             for k in range(6)]
    table = np.column_stack([RTDE_T0 + rec["time"], *(rec.joints(f"joint[k].{v}") for v in ("q", "tau", "tauNominal"))])
    torques = write(tmp_path, " ".join(names) + "\n" + "".join(" ".join(repr(float(v)) for v in row) + "\n"
                                                              for row in table), "torques.csv")
    log = read_log(torques, "rtde-torque")
    assert log.unit == "N·m"
    np.testing.assert_array_equal(log.tau - log.tau_nominal, rec.joints("joint[k].tau") - rec.joints("joint[k].tauNominal"))


def test_a_bad_log_is_one_error_line_of_the_cli(tmp_path, capsys):
    from harness.detect.reference import write_reference
    reference = write_reference(tmp_path / "reference.csv", np.zeros((50, 6)), np.zeros((50, 6)))
    from harness.commission.steps.thresholds_file import file_sha256
    (tmp_path / "th.json").write_text(f'{{"thresholds": [1, 1, 1, 1, 1, 1], "reference_sha256": "{file_sha256(reference)}"}}')
    log = write(tmp_path, "\n".join(UR_ROWS) + "\n")
    cell = replay_only_cell(tmp_path / "cell.toml", "rtde")
    assert cli.main(["replay", str(log), str(cell), "--reference", str(reference), "--thresholds",
                     str(tmp_path / "th.json"), "--out", str(tmp_path / "out")]) == 1
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("kamdtw replay: error: recording '") and "log.csv' line 1: numbers where a header" in line
    assert "preset = \"ur-csv\"" in line and "actual_current_0..5" in line


def still_log(path, step, torque=0.0, samples=20):
    """Our CSV of an arm standing still at the home pose, sampled every `step` s, measuring `torque`."""
    zeros = np.zeros((samples, 6))
    return write_recording(path, RunRecord.of(step * np.arange(1, samples + 1), {
        "joint[k].q": zeros, "joint[k].tau": zeros + torque, "joint[k].tauNominal": zeros}))


@pytest.mark.parametrize("window,step,samples", [("0.012 s", 0.016, 1), ("800 s", 0.004, 200000)])
def test_a_window_in_seconds_outside_the_detectors_range_at_the_logs_step_is_refused(tmp_path, capsys, window, step,
                                                                                    samples):
    """[detector].window in seconds is taken at the logs' step: "0.012 s" is 2 samples at the cell's
    8 ms but 1 at a log's 16 ms (once silently 2), "800 s" 100000 at 8 ms but 200000 at 4 ms. Each
    is refused, naming the cell file's field, the value, its samples and the recording."""
    from harness.detect.reference import write_reference
    cell = tmp_path / "cell.toml"
    cell.write_text(f'[cell]\nrobot = "vp6242"\n[detector]\nwindow = "{window}"\n[recording]\npreset = "kamdtw"\n')
    reference = write_reference(tmp_path / "reference.csv", np.zeros((50, 6)), np.zeros((50, 6)))
    logs = [still_log(tmp_path / f"run{i}.csv", step, torque=0.01 * i) for i in (1, 2)]
    code = cli.main(["-q", "calibrate", str(cell), "--reference", str(reference), "--recording", *map(str, logs),
                     "--out", str(tmp_path / "cell")])
    assert code == 1
    [line] = capsys.readouterr().err.splitlines()
    low, high = 2 * step, 100000 * step
    assert line == (f"kamdtw calibrate: error: {cell} line 4: [detector].window: '{window}' is {samples} "
                    f"sample{'' if samples == 1 else 's'} at the sample step of the recording '{logs[0]}' of {step:g} s: "
                    f"the detector's window is 2 to 100000 samples ({low:g} s to {high:g} s at this step)")
    assert not (tmp_path / "cell" / "thresholds.json").exists()
    assert cli.main(["-q", "teach", str(cell), "--recording", str(logs[0]), "--out", str(tmp_path / "taught")]) == 1
    assert f"'{window}' is {samples} sample" in capsys.readouterr().err
    assert not (tmp_path / "taught" / "reference.csv").exists()


def test_nominal_from_the_model_with_the_logs_own_derivatives_is_the_robot_fmus(tmp_path):
    """With qd and qdd columns, nominal = "model" is exactly the robot FMU's own nominal model:
    pinocchio's RNEA plus the drive's armature, viscous and Coulomb terms, against the C RNEA."""
    from harness.commission.steps.from_recordings import load_recording
    from harness.fmi.driver import Fmu
    from harness.fmi.variables import ROBOT
    scenario = parse_scenario(SOURCE, "recorded.toml")
    cell = make_cell(scenario, tmp_path)
    program, _ = build_program(nominal_scenario(scenario))
    n, signals = 6, ("q", "qd", "qdd", "tau", "tauNominal")
    names = {x: ROBOT.joint_names(x, n) for x in signals + ("qRef", "qdRef", "qddRef")}
    start = {**cell.robot_params, **dict(zip(ROBOT.joint_names("q0", n), map(float, program.q[0])))}
    rows = {x: [] for x in signals}
    with Fmu(cell.robot_fmu, start_values=start, instance_name="robot") as robot:
        for i in range(len(program.t)):
            references = {"qRef": program.q[i], "qdRef": program.qd[i], "qddRef": program.qdd[i]}
            robot.set({**{name: float(v) for x, values in references.items() for name, v in zip(names[x], values)},
                       **{k: v[i].item() for k, v in program.events.items()}})
            robot.do_step(scenario.step)
            out = robot.get([name for x in signals for name in names[x]])
            for x in signals:
                rows[x].append([out[name] for name in names[x]])
    fmu = {x: np.array(v) for x, v in rows.items()}
    path = write_recording(tmp_path / "log.csv", RunRecord.of(scenario.step * np.arange(1, len(program.t) + 1),
                                                              {f"joint[k].{x}": v for x, v in fmu.items()}))
    cell_file = parse_scenario('[cell]\nrobot = "vp6242"\n[recording]\nnominal = "model"\nqd = "qd{k}"\nqdd = "qdd{k}"\n')
    log = load_recording(path, cell_file)
    np.testing.assert_allclose(log.tau_nominal, fmu["tauNominal"], rtol=0, atol=1e-9)


def test_calibrate_from_logs_writes_the_profile_the_cell_asks_for_and_replay_applies_it(runs, tmp_path, capsys):
    """[calibrate] profile = true holds for calibrate --recording as for simulated calibration: the
    same rule (workflow.calibrated_thresholds) writes threshold-profile.csv, thresholds.json names it,
    and replay runs the detector with it."""
    import json
    from harness.detect.profile import profile_limits, read_profile
    recs, [event], robot = runs
    logs = {name: write_recording(tmp_path / f"{name}.csv", rec) for name, rec in recs.items()}
    cell = replay_only_cell(tmp_path / "cell.toml", "kamdtw")
    cell.write_text(cell.read_text() + "[calibrate]\nprofile = true\n")
    out_dir = tmp_path / "commissioned"
    kamdtw("teach", cell, "--recording", logs["teach"], "--out", out_dir, capsys=capsys)
    printed, _ = kamdtw("calibrate", cell, "--reference", out_dir / "reference.csv", "--recording",
                        logs["nominal1"], logs["nominal2"], logs["nominal3"], "--out", out_dir, capsys=capsys)
    assert printed.splitlines()[-1] == (f"written: {out_dir / 'thresholds.json'}, "
                                        f"{(out_dir / 'threshold-profile.csv').resolve()}")
    written = json.loads((out_dir / "thresholds.json").read_text())
    assert written["profile"] == "threshold-profile.csv" and written["reference"] == "reference.csv"
    assert written["recordings"] == [f"../nominal{i}.csv" for i in (1, 2, 3)]
    assert written["false_alarm_rate"]["method"] == "leave one recording out"
    profile = read_profile(out_dir / "threshold-profile.csv", 6)
    on = np.r_[written["thresholds"], written["force_threshold"]] > 0
    constant = np.r_[written["thresholds"], written["force_threshold"]]
    table = np.column_stack([profile.joints, profile.force])
    assert np.all(table[:, on] <= constant[on] + 1e-12) and np.any(table[:, on] < 0.9 * constant[on])
    kamdtw("replay", logs["collision"], cell, "--reference", out_dir / "reference.csv", "--thresholds",
           out_dir / "thresholds.json", "--out", out_dir / "replay", capsys=capsys)
    replayed = read_recording(out_dir / "replay" / "recording.csv")
    ends = np.column_stack([replayed.extra[f"joint[{k}].matchEnd"] for k in range(1, 7)]).astype(int)
    limits = profile_limits(profile, ends)
    cost = np.column_stack([replayed.extra[f"joint[{k}].cost"] for k in range(1, 7)])
    alarm = np.column_stack([replayed.extra[f"joint[{k}].alarm"] for k in range(1, 7)]) > 0
    ready = replayed.extra["ready"] > 0
    np.testing.assert_array_equal(alarm, ready[:, None] & on[:6] & (cost > limits))
    assert alarm.any()
    # the task force's threshold in force at each sample (the report's cost figure draws it), as the FMU applies it
    force_limits = profile.force[profile.at(replayed.extra["force.matchEnd"].astype(int))]
    np.testing.assert_array_equal(replayed.extra["harness.force.thresholdNow"], force_limits)
    np.testing.assert_array_equal(replayed.extra["force.alarm"] > 0, ready & (replayed.extra["force.cost"] > force_limits))


def test_calibrate_from_logs_estimates_the_force_direction_when_asked(runs, tmp_path, capsys):
    import json
    from harness.commission.steps.reference_check import check_reference, estimated_direction
    recs, _, robot = runs
    logs = {name: write_recording(tmp_path / f"{name}.csv", rec) for name, rec in recs.items() if name != "collision"}
    cell = replay_only_cell(tmp_path / "cell.toml", "kamdtw")
    out_dir = tmp_path / "commissioned"
    kamdtw("teach", cell, "--recording", logs["teach"], "--out", out_dir, capsys=capsys)
    printed, _ = kamdtw("calibrate", cell, "--reference", out_dir / "reference.csv", "--recording", logs["nominal1"],
                        logs["nominal2"], "--out", out_dir, "--estimate-force", capsys=capsys)
    direction, frame = estimated_direction(check_reference(parse_scenario(cell.read_text(), str(cell)),
                                                           out_dir / "reference.csv"))
    written = json.loads((out_dir / "thresholds.json").read_text())
    assert written["force_estimated"] and written["force_frame"] == frame
    np.testing.assert_allclose(written["force"], direction, atol=1e-9)
    assert printed.startswith(f"force: [{', '.join(f'{v:.3f}' for v in written['force'])}] ({frame} frame, estimated "
                              "from the reference)")


@pytest.mark.parametrize("window, samples", [("1e-9 s", 1), ("10 s", 1251)])
def test_a_filter_window_beyond_what_the_log_allows_is_refused(window, samples):
    """A [recording] filter_window that rounds to fewer than 5 samples at the log's step, or to more
    than the log holds, was widened or narrowed without a word."""
    from harness.commission.logs.recording_layout import LogRecording, derivatives
    cell = parse_scenario(f'[cell]\nrobot = "vp6242"\n[recording]\nnominal = "model"\nfilter_window = "{window}"\n',
                          "model.toml")
    time = np.arange(200) * 0.008
    log = LogRecording(time=time, q=np.sin(time)[:, None] * np.ones(6), tau=np.zeros((200, 6)),
                       tau_nominal=np.zeros((200, 6)), source="run.csv")
    with pytest.raises(RecordingError, match=rf"recording 'run.csv': \[recording\] filter_window = .* is {samples} samples "
                                             r"at the log's step of 0.008 s: the filter of q takes 5 to the log's 200"):
        derivatives(log, cell.recording.filter_window)
    assert derivatives(log, None)[2] == 7          # the default: 0.05 s at 8 ms, odd


# ------------------------------------------------------------- a preset's guesses checked against the file
def test_a_preset_refuses_columns_that_do_not_fit_it(runs, tmp_path, capsys):
    """An older 25-column UR file whose columns 20-25 hold another signal (here joint temperatures)
    is refused naming the column, and read with nominal = "zero" where the cell says so; a file of
    another column count is refused naming the counts the preset knows."""
    recs, _, robot = runs
    full = write_ur_csv(tmp_path / "full.csv", recs["teach"], robot)
    rows = [line.split(",")[:19] for line in full.read_text().splitlines()]
    temperatures = 31.0 + 0.01 * np.arange(len(rows))
    older = write(tmp_path, "".join(",".join(row + [repr(float(t))] * 6) + "\n" for row, t in zip(rows, temperatures)),
                  "older.csv")
    with pytest.raises(RecordingError, match=r"older.csv': column 20 does not fit joint 1's nominal of layout ur-csv"):
        read_log(older, "ur-csv")
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    assert cli.main(["teach", str(cell), "--recording", str(older), "--out", str(tmp_path / "refused")]) == 1
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("kamdtw teach: error: recording '") and 'nominal = "zero"' in line, line
    zero = tmp_path / "zero.toml"      # the deviations as they are (no median of three): the measured current
    zero.write_text(cell.read_text().replace("[detector]\n", "[detector]\ndeviation_filter = \"none\"\n")
                    + 'nominal = "zero"\n')
    kamdtw("teach", zero, "--recording", older, "--out", tmp_path / "zero", capsys=capsys)
    from harness.detect.reference import read_reference
    _, deviation = read_reference(tmp_path / "zero" / "reference.csv")
    np.testing.assert_allclose(deviation, amperes(robot, recs["teach"].joints("joint[k].tau")), rtol=1e-12, atol=1e-12)
    wider = write(tmp_path, "".join(",".join(line.split(",") + ["0"] * 6) + "\n"
                                    for line in full.read_text().splitlines()), "wider.csv")
    with pytest.raises(RecordingError, match="line 1: 37 columns, but a file of layout ur-csv has 25 or 31"):
        read_log(wider, "ur-csv")


def test_a_log_cut_short_in_its_last_line_is_read_without_it(runs, tmp_path, capsys):
    """A logger stopped in the middle of its last line: the line is left out with one warning naming
    it, and the log teaches the reference its other lines give."""
    recs, _, robot = runs
    full = write_ur_csv(tmp_path / "full.csv", recs["teach"], robot)
    lines = full.read_text().splitlines()
    for cut_at in (len(lines[-1]) // 2, lines[-1].rindex(",") + 1):      # values missing; the last one cut to nothing
        cut = write(tmp_path, "\n".join(lines[:-1] + [lines[-1][:cut_at]]), f"cut{cut_at}.csv")
        cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
        _, warned = kamdtw("teach", cell, "--recording", cut, "--out", tmp_path / f"cut{cut_at}", capsys=capsys)
        assert f"cut{cut_at}.csv' line {len(lines)}: the last line is cut short" in warned, warned
        t = UR_CSV_T0 + recs["teach"]["time"]
        kamdtw("teach", cell, "--recording", full, "--to", t[-2], "--out", tmp_path / "whole", capsys=capsys)
        assert (tmp_path / f"cut{cut_at}" / "reference.csv").read_bytes() == \
            (tmp_path / "whole" / "reference.csv").read_bytes().replace(b"full.csv", f"cut{cut_at}.csv".encode())
    corrupt = write(tmp_path, "\n".join(lines[:5] + ["x" + lines[5]] + lines[6:]) + "\n", "corrupt.csv")
    with pytest.raises(RecordingError, match="line 6, column 1: 'x"):      # a bad line inside is no cut
        read_log(corrupt, "ur-csv")


def test_a_sample_logged_twice_is_read_once_with_a_warning_naming_its_lines(runs, tmp_path, capsys):
    """A logger that writes a sample twice (the same line again): the copy is left out with one
    warning naming it, and the log teaches the reference the log without it teaches; the same time
    with other values is no copy and still refused."""
    recs, _, robot = runs
    full = write_ur_csv(tmp_path / "full.csv", recs["teach"], robot)
    lines = full.read_text().splitlines()
    twice = write(tmp_path, "\n".join(lines[:40] + [lines[39]] + lines[40:300] + [lines[299]] + lines[300:]) + "\n",
                  "twice.csv")
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    _, warned = kamdtw("teach", cell, "--recording", twice, "--out", tmp_path / "twice", capsys=capsys)
    assert "twice.csv': 2 samples logged twice (line 41 repeats line 40, line 302 repeats line 301)" in warned, warned
    kamdtw("teach", cell, "--recording", full, "--out", tmp_path / "once", capsys=capsys)
    taught, once = ((tmp_path / name / "reference.csv").read_text().splitlines() for name in ("twice", "once"))
    first, last = (line.split(",")[0] for line in (lines[0], lines[-1]))
    assert taught[3].startswith(f"# source: recorded: twice.csv line 1 (time {first[:9]}")
    assert taught[3].endswith(f"to line {len(lines) + 2} (time {last[:9]})")
    assert taught[:3] + taught[4:] == once[:3] + once[4:]
    other = lines[39].split(",")
    other[3] = repr(float(other[3]) + 0.01)
    clash = write(tmp_path, "\n".join(lines[:40] + [",".join(other)] + lines[40:]) + "\n", "clash.csv")
    with pytest.raises(RecordingError, match="line 41, column 1: time '.*' repeats after"):
        read_log(clash, "ur-csv")


def test_resampling_interpolates_each_signal_and_keeps_the_nearest_line():
    from harness.commission.logs.recording_layout import LogRecording
    time = np.array([0.0, 0.011, 0.019, 0.031, 0.040])       # a jittering 10 ms clock
    signal = np.column_stack([2.0 * time + 1.0, -time])
    rec = LogRecording(time, signal, 3 * signal, signal, {}, "log.csv", np.array([2, 3, 4, 5, 6]),
                       [f"{t:g}" for t in time], signal, None, "A", "ur-csv")
    out = rec.resampled(0.008)
    np.testing.assert_allclose(out.time, [0.0, 0.008, 0.016, 0.024, 0.032, 0.040], atol=1e-15)
    np.testing.assert_allclose(out.q, np.column_stack([2.0 * out.time + 1.0, -out.time]), atol=1e-12)
    np.testing.assert_allclose(out.tau, 3 * out.q, atol=1e-12)
    assert out.qdd is None and out.qd is not None
    assert list(out.lines) == [2, 3, 4, 4, 5, 6]        # 0.024 is nearer 0.019 than 0.031


def test_calibration_recordings_of_another_rate_are_resampled_to_the_reference(runs, tmp_path, capsys):
    recs, _, robot = runs
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    kamdtw("teach", cell, "--recording", write_ur_csv(tmp_path / "teach.csv", recs["teach"], robot),
           "--out", tmp_path, capsys=capsys)
    slow = [write_ur_csv(tmp_path / f"slow{i}.csv", recs[f"nominal{i}"], robot, every=2) for i in (1, 2)]
    _, warned = kamdtw("calibrate", cell, "--reference", tmp_path / "reference.csv", "--recording", *slow,
                       "--out", tmp_path, capsys=capsys)
    assert "slow1.csv' is sampled at 62.5 Hz (step 0.016 s), the reference" in warned, warned
    assert "resampled to the reference's step for calibration" in warned
    assert "taught at 125 Hz" not in warned     # resampled, the rates agree: no mismatch is left to warn of
    assert (tmp_path / "thresholds.json").exists()


def test_a_log_with_qd_alone_feeds_the_detector_the_logs_qd(runs, tmp_path, capsys):
    """UR's CSV has qd but no qdd: the payload levers take the log's qd and its derivative, so a
    jittering clock is no reason for the detector's warning that its estimate from q assumes even
    steps."""
    from harness.commission.logs.recording_layout import LogRecording, measured_motion
    recs, _, robot = runs
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    kamdtw("teach", cell, "--recording", write_ur_csv(tmp_path / "teach.csv", recs["teach"], robot),
           "--out", tmp_path, capsys=capsys)
    # the reference carries the log's qd and the qdd derived from it, for the reference's levers
    from harness.detect.reference import read_reference_samples
    taught = read_reference_samples(tmp_path / "reference.csv")
    central = (taught.q[2:] - taught.q[:-2]) / (2 * 0.008)
    assert taught.qd is not None and np.median(np.abs(central - taught.qd[1:-1])) <= 1e-2 * np.max(np.abs(taught.qd))
    thresholds = tmp_path / "thresholds.json"
    thresholds.write_text('{"thresholds": [1, 1, 1, 1, 1, 1], "force_threshold": 1}')
    rec = recs["nominal1"].copy()
    rec.time = rec.time + np.random.default_rng(3).uniform(-0.001, 0.001, len(rec.time))
    _, warned = kamdtw("replay", write_ur_csv(tmp_path / "jitter.csv", rec, robot), cell, "--reference",
                       tmp_path / "reference.csv", "--thresholds", thresholds, "--out", tmp_path / "out", capsys=capsys)
    assert "velocity.sampleTime" not in warned, warned
    t = np.arange(40) * 0.01
    qd = np.column_stack([t ** 2, 3 * t])
    log = LogRecording(t, qd, qd, qd, {}, "log.csv", np.arange(40), [], qd, None, "A", "ur-csv")
    got_qd, got_qdd = measured_motion(log)
    assert got_qd is qd
    np.testing.assert_allclose(got_qdd, np.column_stack([2 * t, np.full(40, 3.0)]), atol=1e-9)


class Resampled:
    """A run's signals interpolated onto samples `step` apart from its start, as a log of another
    rate holds them (for write_ur_csv)."""

    def __init__(self, rec, step):
        self.rec, self.t = rec, np.arange(0.0, rec["time"][-1], step)

    def __getitem__(self, name):
        return self.t if name == "time" else np.interp(self.t, self.rec["time"], self.rec[name])

    def joints(self, name):
        return np.column_stack([np.interp(self.t, self.rec["time"], c) for c in self.rec.joints(name).T])


class Joined:
    """Runs one after the other in one log, each GAP s after the end of the one before (for
    write_ur_csv); starts: where each run begins in the joined time."""
    GAP = 1.0

    def __init__(self, *recs):
        self.recs, self.starts, start = recs, [], 0.0
        for rec in recs:
            self.starts.append(start)
            start += rec["time"][-1] + self.GAP

    def __getitem__(self, name):
        assert name == "time"
        return np.concatenate([start + rec["time"] for start, rec in zip(self.starts, self.recs)])

    def joints(self, name):
        return np.vstack([rec.joints(name) for rec in self.recs])

    def segment(self, i):
        """--from, --to of run i, in the log's own time (UR_CSV_T0 on)."""
        time = self.recs[i]["time"]
        return (float(UR_CSV_T0 + self.starts[i] + time[0] - 1e-6),
                float(UR_CSV_T0 + self.starts[i] + time[-1] + 1e-6))


def packaged_start_values(fmu):
    import xml.etree.ElementTree as ET
    import zipfile
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    values = {sv.get("name"): next(iter(sv)).get("start") for sv in root.iter("ScalarVariable")}
    return values, float(root.find("DefaultExperiment").get("stepSize"))


def test_a_cell_taught_from_logs_of_another_rate_is_packaged_at_the_references_step(runs, tmp_path, capsys):
    """Logs at 100 Hz on a cell of [cell].step 8 ms and a window of "0.5 s": calibrate states the
    window (50 samples) and step (0.01 s) it calibrated with, and package and export-ssp run the
    detector at the reference's step (window 50, velocity.sampleTime 0.01, once 62 and 0.008 at
    the cell's step), an older thresholds file without them too; thresholds of another window or
    step are refused, naming both files."""
    import json
    import zipfile
    recs, _, robot = runs
    cell = tmp_path / "cell.toml"
    cell.write_text('[cell]\nrobot = "vp6242"\n[detector]\nwindow = "0.5 s"\n[recording]\npreset = "ur-csv"\n')
    logs = {name: write_ur_csv(tmp_path / f"{name}.csv", Resampled(recs[name], 0.01), robot)
            for name in ("teach", "nominal1", "nominal2")}
    kamdtw("teach", cell, "--recording", logs["teach"], "--out", tmp_path, capsys=capsys)
    reference = tmp_path / "reference.csv"
    assert "# sample step: 0.01 s (100 Hz)" in reference.read_text().splitlines()[:4]
    kamdtw("calibrate", cell, "--reference", reference, "--recording", logs["nominal1"], logs["nominal2"],
           "--out", tmp_path, capsys=capsys)
    thresholds = tmp_path / "thresholds.json"
    calibrated = json.loads(thresholds.read_text())
    assert calibrated["window"] == 50 and calibrated["sample_step"] == pytest.approx(0.01, rel=1e-9)

    def package(name, document):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(document))
        code = cli.main(["-q", "package", str(cell), "--reference", str(reference), "--thresholds", str(path),
                         "--out", str(tmp_path / f"{name}.fmu")])
        return code, path, capsys.readouterr()

    older = {k: v for k, v in calibrated.items() if k not in ("window", "sample_step")}
    for name, document in (("calibrated", calibrated), ("older", older)):
        code, _, (_, err) = package(name, document)
        assert code == 0 and "warning" not in err, err
        start, step = packaged_start_values(tmp_path / f"{name}.fmu")
        assert (start["window"], float(start["velocity.sampleTime"]), step) == ("50", 0.01, 0.01)
    for key, value in (("window", 62), ("sample_step", 0.008)):
        code, path, (out, err) = package(f"other-{key}", {**calibrated, key: value})
        assert code == 1 and not out and not (tmp_path / f"other-{key}.fmu").exists()
        [line] = err.splitlines()
        assert line.startswith(f"kamdtw package: error: thresholds file '{path}' was calibrated with a window of "), line
        assert f"the reference '{reference}' runs with a window of 50 samples at a sample step of 0.01 s" in line, line
    assert cli.main(["-q", "export-ssp", str(cell), "--reference", str(reference), "--thresholds", str(path),
                     "--out", str(tmp_path / "other.ssp")]) == 1
    assert "kamdtw export-ssp: error: thresholds file" in capsys.readouterr().err
    kamdtw("-q", "export-ssp", cell, "--reference", reference, "--thresholds", thresholds, "--flavour", "libcosim",
           "--out", tmp_path / "cell.ssp", capsys=capsys)
    with zipfile.ZipFile(tmp_path / "cell.ssp") as zf:
        detector = zf.read("resources/detector.ssv").decode()
    assert re.search(r'name="window"><ssv:Integer value="50"', detector), detector
    assert re.search(r'name="velocity.sampleTime"><ssv:Real value="0.01"', detector), detector


def test_calibrate_and_replay_cut_a_long_log_as_teach_does(runs, tmp_path, capsys):
    """One log of three nominal runs: calibrate --from/--to, each segment a run, gives the thresholds
    and false alarms of the three runs' own logs, and prints the task force channel's threshold
    beside the joints'; replay --from/--to of a log of a nominal run and the collision replays the
    collision as its own log does."""
    import json
    recs, [(start, end, label)], robot = runs
    cell = replay_only_cell(tmp_path / "cell.toml", "ur-csv")
    kamdtw("teach", cell, "--recording", write_ur_csv(tmp_path / "teach.csv", recs["teach"], robot),
           "--out", tmp_path, capsys=capsys)
    reference = tmp_path / "reference.csv"
    nominal = [recs[f"nominal{i}"] for i in (1, 2, 3)]
    apart = [write_ur_csv(tmp_path / f"nominal{i}.csv", rec, robot) for i, rec in enumerate(nominal, 1)]
    joined = Joined(*nominal)
    long_log = write_ur_csv(tmp_path / "long.csv", joined, robot)
    cuts = [arg for i in range(3) for arg in ("--from", joined.segment(i)[0], "--to", joined.segment(i)[1])]
    printed = {}
    for name, argv in (("apart", ["--recording", *apart]), ("cut", ["--recording", long_log, *cuts])):
        printed[name], _ = kamdtw("calibrate", cell, "--reference", reference, *argv, "--out", tmp_path / name,
                                  capsys=capsys)
    apart_doc, cut_doc = (json.loads((tmp_path / name / "thresholds.json").read_text()) for name in ("apart", "cut"))
    assert cut_doc["runs"] == 3
    for key in ("thresholds", "force_threshold", "peak_costs"):
        np.testing.assert_allclose(cut_doc[key], apart_doc[key], rtol=1e-9, atol=0)
    assert cut_doc["false_alarm_rate"] == apart_doc["false_alarm_rate"]
    assert cut_doc["force_threshold"] > 0
    joints = ", ".join(f"J{k + 1} {v:.3f}" if v > 0 else f"J{k + 1} off" for k, v in enumerate(cut_doc["thresholds"]))
    assert f"thresholds: {joints}, task force {cut_doc['force_threshold']:.3f}\n" in printed["cut"], printed["cut"]

    thresholds = tmp_path / "cut" / "thresholds.json"
    both = Joined(recs["nominal1"], recs["collision"])
    t0, t1 = both.segment(1)
    events = tmp_path / "events.csv"
    events.write_text(f"start,end,label\n{t0 + start!r},{t0 + end!r},{label}\n")
    out, _ = kamdtw("replay", write_ur_csv(tmp_path / "both.csv", both, robot), cell, "--reference", reference,
                    "--thresholds", thresholds, "--events", events, "--from", t0, "--to", t1,
                    "--out", tmp_path / "part", capsys=capsys)
    assert "events: 1 of 1 detected, " in out, out
    kamdtw("replay", write_ur_csv(tmp_path / "collision.csv", recs["collision"], robot), cell, "--reference",
           reference, "--thresholds", thresholds, "--out", tmp_path / "whole", capsys=capsys)
    part, whole = (read_recording(tmp_path / name / "recording.csv") for name in ("part", "whole"))
    np.testing.assert_allclose(part.time - part.time[0], whole.time - whole.time[0], atol=1e-9)
    for column in ("joint[1].cost", "joint[3].cost", "force.cost", "alarm"):
        np.testing.assert_allclose(part.extra[column], whole.extra[column], rtol=1e-9, atol=1e-12)
    code = cli.main(["-q", "replay", str(tmp_path / "both.csv"), str(cell), "--reference", str(reference),
                     "--thresholds", str(thresholds), "--from", "0", "--to", "1", "--from", "2", "--to", "3",
                     "--out", str(tmp_path / "two")])
    assert code == 1
    assert capsys.readouterr().err == "kamdtw replay: error: 2 segments (--from, --to): replay takes 1\n"
