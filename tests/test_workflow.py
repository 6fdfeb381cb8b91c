"""The commissioning workflow: scenario files with clear errors, recordings, teach / calibrate /
monitor / replay / package / export-ssp, and the CLI."""
import hashlib
import json
import textwrap

import numpy as np
import pytest

from harness import cli
from harness.detect.twin import run_detector
from harness.commission.cell.cell_fmus import detector_settings
from harness.fmi.record import RunRecord
from harness.commission.logs.recording import RecordingError, read_recording, write_recording
from harness.commission.logs.recording_layout import read_rtde
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.cell.scenario import ScenarioError, load_scenario, parse_scenario
from harness.commission.steps.export import export_ssp, package
from harness.commission.steps.pipeline import calibrate, monitor, replay, teach
from harness.commission.steps.from_simulation import TeachError

SMALL = textwrap.dedent("""
    name = "small cell"
    [cell]
    robot = "vp6242"
    noise = 0.05
    [task]
    kind = "load-manipulation"
    pick = [0.0, 0.9, 0.6, 0.0, 0.9, 0.0]
    places = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0]]
    [detector]
    window = 40
    [calibrate]
    runs = 3
    [[anomaly]]
    kind = "collision"
    time = 1.2
    duration = 0.2
    force = [0.0, 60.0, 0.0]
    link = 3
    point = [0.0, 0.0, 0.1]
""")


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    out = tmp_path_factory.mktemp("cell")
    scenario = parse_scenario(SMALL, "small.toml")
    reference = teach(scenario, out)
    result = calibrate(scenario, reference, out)
    return scenario, reference, np.array(result.thresholds), out, result


# ---------------------------------------------------------------- scenario files

@pytest.mark.parametrize("change,message", [
    (("noise = 0.05", 'noise = "loud"'), "small.toml line 5: [cell].noise: must be a number"),
    (("window = 40", "window = 1"), "line 11: [detector].window: 1 is out of range"),
    (('kind = "collision"', 'kind = "earthquake"'), "line 15: [anomaly].kind: 'earthquake' is not one of"),
    (('robot = "vp6242"', 'robot = "r2d2"'), "line 4: [cell].robot: 'r2d2' is neither a built-in robot"),
    (("pick = [0.0, 0.9, 0.6, 0.0, 0.9, 0.0]", "pick = [0.0, 0.9]"), "line 8: [task].pick: must be a list of 6 numbers"),
    (("runs = 3", "runs = 3\nrepeats = 4"), "line 14: [calibrate].repeats: unknown field"),
    (("link = 3", "link = 9"), "line 19: [anomaly].link: 9 is out of range"),
    (("[detector]", "[detector"), "small.toml: "),
])
def test_scenario_errors_name_line_and_field(change, message):
    text = SMALL.replace(change[0], change[1])
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "small.toml")
    assert message in str(info.value)


def test_built_in_scenarios_load():
    for name in ("load-manipulation", "snap-fit"):
        s = load_scenario(name)
        assert s.targets.shape[1] == 6 and s.anomalies
    with pytest.raises(ScenarioError, match="no such file or built-in scenario"):
        load_scenario("no-such-cell")


# ---------------------------------------------------------------- the workflow

def test_calibration_gives_thresholds_and_a_false_alarm_estimate(cell):
    scenario, reference, thresholds, out, result = cell
    assert (thresholds > 0).all() and result.force_threshold > 0     # the residuals watch every joint, and the force
    peaks = np.array(result.peak_costs)
    np.testing.assert_allclose(thresholds[1], scenario.margin * peaks[:, 1].max())
    assert 0.0 <= result.false_alarm_rate.samples <= 1.0
    assert result.false_alarm_rate.method == "leave one run out"
    written = json.loads((out / "thresholds.json").read_text())
    # thresholds.json holds the calibration field for field, in this order (what its readers rely on)
    assert list(written) == ["robot", "scenario", "runs", "margin", "pose_variation", "timing_variation", "pause",
                             "lever_mode", "thresholds", "force_threshold", "monitored", "peak_costs",
                             "false_alarm_rate", "reference", "force", "force_frame", "force_estimated", "advice",
                             "profile", "reference_sha256", "window", "sample_step", "lever_min"]
    # the window and the sample step it was calibrated with, for package to hold it to the reference's
    assert (written["window"], written["sample_step"]) == (40, scenario.step)
    assert list(written["false_alarm_rate"]) == ["samples", "cycles", "cycles_upper_95", "method"]
    assert written["thresholds"] == result.thresholds and written["peak_costs"] == result.peak_costs
    assert written["false_alarm_rate"]["cycles_upper_95"] == result.false_alarm_rate.cycles_upper_95
    assert written["robot"] == scenario.robot
    # the reference by its path relative to the thresholds file's folder, and by its content
    assert written["reference"] == "reference.csv" and result.reference == str(reference.resolve())
    assert written["reference_sha256"] == hashlib.sha256(reference.read_bytes()).hexdigest() == result.reference_sha256


def test_monitor_detects_the_collision_and_the_packaged_fmu_reproduces_it(cell, tmp_path):
    scenario, reference, thresholds, out, _ = cell
    run = monitor(scenario, reference, thresholds, tmp_path / "run")
    summary = run.report.summary_data
    [hit] = summary.anomalies
    assert hit["detected"] and hit["delay"] < 0.1 and summary.false_alarm_samples == 0
    rec = read_recording(tmp_path / "run" / "recording.csv")
    np.testing.assert_array_equal(rec.q, run.recording.joints("joint[k].q"))          # the recording round-trips exactly
    np.testing.assert_array_equal(rec.extra["joint[2].cost"], run.recording.joints("joint[k].cost")[:, 1])
    # the packaged detector, run alone by fmpy on the recorded signals, gives the same outputs
    fmu = package(scenario, reference, thresholds, tmp_path / "Packaged.fmu")
    # the robot's qd, qdd as monitor fed them (a load's force_mode payload, velocity.source 1)
    motion = {key: np.column_stack([rec.extra[f"joint[{k + 1}].{key}"] for k in range(6)]) for key in ("qd", "qdd")}
    alone = run_detector(fmu, rec.q, tau=rec.tau, tau_nominal=rec.tau_nominal, **motion)
    np.testing.assert_array_equal(alone.joints("joint[k].cost"), run.recording.joints("joint[k].cost"))
    np.testing.assert_array_equal(alone.joints("joint[k].alarm").astype(bool), run.recording.joints("joint[k].alarm"))


def test_replay_of_our_recording_and_of_a_ur_rtde_log(cell, tmp_path):
    scenario, reference, thresholds, out, _ = cell
    run = monitor(scenario, reference, thresholds, tmp_path / "run")
    rec = run.recording
    ours = replay(tmp_path / "run" / "recording.csv", scenario, reference, thresholds, tmp_path / "replay")
    np.testing.assert_array_equal(ours.recording.joints("joint[k].cost"), rec.joints("joint[k].cost"))
    # the same signals as a UR RTDE log (space separated, record.py's column names)
    log = tmp_path / "robot_data.csv"
    with open(log, "w") as fh:
        cols = ["timestamp"] + [f"actual_q_{k}" for k in range(6)] + [f"actual_current_{k}" for k in range(6)] + \
            [f"target_current_{k}" for k in range(6)] + ["robot_mode"]
        fh.write(" ".join(cols) + "\n")
        for i in range(len(rec["time"])):
            row = [1000.0 + rec["time"][i], *(rec[f"joint[{k}].{v}"][i] for v in ("q", "tau", "tauNominal") for k in range(1, 7)),
                   7]
            fh.write(" ".join(repr(float(v)) for v in row) + "\n")
    parsed = read_rtde(log)
    np.testing.assert_allclose(parsed.time, 1000.0 + rec["time"], atol=1e-9)     # the log's own times
    from harness.commission.logs.recording_layout import RecordingWarning
    with pytest.warns(RecordingWarning, match="holds deviations in N·m, the recording .* in A"):   # torques as currents
        rtde = replay(log, scenario, reference, thresholds, tmp_path / "replay-rtde")
    # an RTDE log holds no qdd: the payload's levers take qd, qdd estimated from q, as they do for
    # our recording without its qd, qdd columns
    write_recording(tmp_path / "no-motion.csv", rec.without("joint[k].qd", "joint[k].qdd"))
    estimated = replay(tmp_path / "no-motion.csv", scenario, reference, thresholds, tmp_path / "replay-estimated")
    assert detector_settings(scenario, scenario_robot(scenario)).takes_motion_inputs
    np.testing.assert_array_equal(rtde.recording.joints("joint[k].cost"), estimated.recording.joints("joint[k].cost"))
    assert rtde.report.summary_data.alarm_samples.sum() == estimated.report.summary_data.alarm_samples.sum()
    assert rtde.report.summary_data.alarm_samples.sum() > 0           # the 60 N collision, found either way


def test_the_simulated_teach_stores_the_robots_qd_and_qdd(cell):
    """A load cell's detector takes the robot's qd, qdd (force_mode "payload", velocity.source 1):
    its taught reference holds them beside q, through the header comment the teach adds; they are
    the derivatives of the reference's own q (central differences, away from the servo's jumps)."""
    from harness.detect.reference import read_reference_samples
    _, reference, _, _, _ = cell
    samples = read_reference_samples(reference)
    assert samples.qd is not None and samples.qd.shape == samples.q.shape == samples.qdd.shape
    assert "# sample step: 0.008 s (125 Hz)" in reference.read_text().splitlines()[:4]
    central = (samples.q[2:] - samples.q[:-2]) / (2 * 0.008)
    assert np.median(np.abs(central - samples.qd[1:-1])) <= 1e-3 * np.max(np.abs(samples.qd))
    assert np.max(np.abs(samples.qd)) > 0.1 and np.max(np.abs(samples.qdd)) > 1.0


def test_an_interrupted_re_teach_keeps_the_old_reference(cell, tmp_path, monkeypatch):
    """Ctrl-C in the middle of a teach: the FMUs are freed without fmi2Terminate, which would end
    the teach phase as if complete and write the partial reference over the good one."""
    import shutil
    from harness.fmi.driver import Fmu
    scenario, reference, _, _, _ = cell
    good = shutil.copy(reference, tmp_path / "reference.csv")
    before = open(good, "rb").read()
    do_step, calls = Fmu.do_step, []

    def interrupted(self, step_size):
        calls.append(self.instance_name)
        if len(calls) == 2 * 500:                  # robot and detector, 500 steps each: a third of the cycle
            raise KeyboardInterrupt
        do_step(self, step_size)

    monkeypatch.setattr(Fmu, "do_step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        teach(scenario, tmp_path)
    assert open(good, "rb").read() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fmus", "reference.csv"]


def test_teach_fails_when_the_fmu_cannot_write_the_reference(cell, tmp_path):
    scenario = cell[0]
    (tmp_path / "reference.csv").mkdir()               # the FMU cannot write there: an fmi2Error
    with pytest.raises(TeachError, match=r"^detector: at fmi2Terminate: the taught reference \(\d+ samples\) was not "
                                         "stored: cannot write reference file '.*reference.csv': it is a directory"):
        teach(scenario, tmp_path)


@pytest.mark.parametrize("writes,said,message", [
    (None, None, "was not written by this run$"),
    (None, "cannot rename the new reference into place", r"was not written by this run \(the detector FMU warned: "
                                                          r"cannot rename the new reference into place\)"),
    (3, None, "holds 3 samples, the detector taught 5")])
def test_teach_fails_unless_this_run_wrote_the_whole_reference(cell, tmp_path, monkeypatch, writes, said, message):
    """A stale reference left in place (the FMU said nothing), or one of another length, is not
    taken for the one just taught."""
    from harness.commission.steps import from_simulation as workflow
    from harness.detect.reference import write_reference
    from harness.fmi.driver import LogMessage
    scenario, reference, _, _, _ = cell
    stale = tmp_path / "reference.csv"
    stale.write_bytes(open(reference, "rb").read())

    def run_cell(cell_, program, detector, **_):
        if writes:
            write_reference(detector.reference_output_file, np.zeros((writes, 6)), np.zeros((writes, 6)))
        messages = [LogMessage("Warning", "logStatusWarning", said, "detector")] if said else []
        return RunRecord(np.array([0.008, 0.016]), {"referenceLength": np.array([1, 5])}, messages)

    monkeypatch.setattr(workflow, "run_cell", run_cell)
    with pytest.raises(TeachError, match=message):
        teach(scenario, tmp_path)


@pytest.mark.parametrize("content,message", [
    ("time,q1,tau1\n0,1,2\n", "missing column(s) tauNominal1"),
    ("time,q1,tau1,tauNominal1\n0,1,2,3\n0.1,1,x,3\n", "line 3, column 3 (tau1): 'x' is not a number"),
    ("time,q1,tau1,tauNominal1\n0,1,2,3\n0.1,1,2\n", "line 3: 3 values, expected 4"),
    ("time,q1,tau1,tauNominal1\n0,1,2,3\n0,1,2,3\n", "line 3, column 1 (time): time '0' repeats after '0' on line 2"),
    ("", "is empty"),
])
def test_bad_recordings_name_line_and_column(tmp_path, content, message):
    path = tmp_path / "rec.csv"
    path.write_text(content)
    with pytest.raises(RecordingError) as info:
        read_recording(path)
    assert message in str(info.value)


def test_export_ssp_simulates_in_fmpy(cell, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp
    scenario, reference, thresholds, out, _ = cell
    ssp = export_ssp(scenario, reference, thresholds, tmp_path / "cell.ssp")
    result = simulate_ssp(str(ssp), stop_time=0.4, step_size=0.008,
                          input={"joint[2].qRef": lambda t: 0.9 + 0.1 * np.sin(5 * t),
                                 "joint[3].qRef": lambda t: 0.6, "joint[5].qRef": lambda t: 0.9})
    names = result.dtype.names
    assert "alarm" in names and "joint[2].cost" in names
    assert np.all(np.isfinite(result["joint[2].cost"]))


def test_snap_fit_cell_flags_the_misaligned_insertion(tmp_path):
    scenario = load_scenario("snap-fit")
    reference = teach(scenario, tmp_path)
    calibration = calibrate(scenario, reference, tmp_path)
    assert max(calibration.thresholds) > 0 and calibration.force_threshold > 0
    run = monitor(scenario, reference, calibration, tmp_path / "run")         # the joints' and the force's
    summary = run.report.summary_data
    [misaligned] = summary.anomalies
    assert misaligned["detected"] and summary.false_alarm_samples == 0


# ---------------------------------------------------------------- the CLI

@pytest.mark.parametrize("command", ["build", "demo", "teach", "calibrate", "monitor", "cosim", "replay", "package",
                                     "export-ssp", "bench"])
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main([command, "--help"])
    assert info.value.code == 0 and "usage: kamdtw" in capsys.readouterr().out


def test_cli_reports_bad_scenarios_clearly(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.replace("window = 40", "window = -3"))
    assert cli.main(["teach", str(bad), "--out", str(tmp_path)]) == 1         # a runtime error; usage errors are 2
    assert "bad.toml line 11: [detector].window: -3 is out of range" in capsys.readouterr().err


def test_packaged_fmu_validates_and_bad_start_values_are_named(cell, tmp_path):
    import zipfile
    from fmpy.validation import validate_fmu
    from harness.fmi.driver import Fmu
    scenario, reference, thresholds, out, _ = cell
    fmu = package(scenario, reference, thresholds, tmp_path / "Packaged.fmu")
    assert validate_fmu(str(fmu)) == []
    with Fmu(fmu) as inst:                       # no start values set by the master: the FMU's own hold
        assert inst.get(["window", "joint[2].threshold", "referenceLength"]) == \
            {"window": 40, "joint[2].threshold": thresholds[1],
             "referenceLength": sum(not line.startswith("#") for line in open(reference)) - 1}
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/startValues.txt":
                data += b"window = many\n"
            dst.writestr(item, data)
    with pytest.raises(Exception) as info:
        Fmu(broken)
    assert "startValues.txt line" in str(info.value) and "expected 'name = value'" in str(info.value)


def test_the_match_figure_draws_the_reference_as_the_detector_matches_it(cell, tmp_path, monkeypatch, capsys,
                                                                          detector_fmu):
    """kamdtw monitor's match.png draws the reference as the FMU holds it: in the cell's lever mode
    (the residual by default: torques in N m left by the task force), with its payload levers and
    its tool point (the payload's centre of mass), not divided by unsigned flange levers."""
    from harness.commission.reports import report
    from harness.detect.reference import read_reference_samples
    scenario, reference, _, out, _ = cell
    drawn = {}
    figure_pngs = report.figure_pngs

    def drawing(data, reference=None, window=None, joints=None):
        drawn["reference"] = reference
        return figure_pngs(data, reference, window, joints)

    monkeypatch.setattr(report, "figure_pngs", drawing)
    (tmp_path / "small.toml").write_text(SMALL)
    code = cli.main(["--quiet", "monitor", str(tmp_path / "small.toml"), "--reference", str(reference),
                     "--thresholds", str(out / "thresholds.json"), "--out", str(tmp_path / "run")])
    capsys.readouterr()
    assert code == 0 and (tmp_path / "run" / "match.png").is_file()
    settings = detector_settings(scenario, scenario_robot(scenario))
    assert settings.lever_mode == "residual" and settings.force_mode == "payload"
    q, deviation, qd, qdd = read_reference_samples(reference)
    # the FMU's own: the reference taught again from the robot's qd, qdd its file holds, each sample's
    # scaled deviation as it matches it (the default's median of three of each channel, from the first
    # sample on, as the reference's own)
    assert settings.deviation_filter == "median3-channels"
    held = run_detector(detector_fmu, q, deviation, parameters=settings.to_params(),
                        teach=np.ones(len(q), bool), outputs=("scaled",), qd=qd, qdd=qdd).joints("joint[k].scaled")
    np.testing.assert_array_equal(drawn["reference"][0], deviation)
    np.testing.assert_allclose(drawn["reference"][1], held, rtol=1e-8, atol=1e-9)
