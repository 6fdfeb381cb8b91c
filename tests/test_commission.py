"""kamdtw commission: the steps in one go give what the manual steps give, one report covers them,
the first failing check stops the run with one error line, and --identify commissions the
detector with a table identified on the arm."""
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from harness import cli
from harness.commission.steps import commission_cell as guided
from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.steps.commission_cell import IDENTIFY_TOLERANCE, STEPS, commission_cell
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.cell.scenario import load_scenario
from harness.detect.levers import lever_lengths
from harness.detect.reference import read_reference
from harness.model.robots import load_robot

BUILT_IN = Path(__file__).resolve().parents[1] / "harness" / "commission" / "cell" / "scenarios"

# a VP-6242 working near upright with a heavy load: its tool point stays almost above every joint
# axis, so the load's weight shows in the torques but no lever reaches check.USABLE_LEVER
UPRIGHT = """
name = "upright"
[cell]
robot = "vp6242"
noise = 0.05
[task]
kind = "load-manipulation"
pick = [0.0, 0.02, 1.19, -0.13, 0.37, 0.0]
places = [[0.6, 0.05, 1.15, -0.1, 0.35, 0.3]]
payload_mass = 20.0
[detector]
window = 40
lever_mode = "clamp"
force = [0.0, 0.0, -1.0]
[calibrate]
runs = 2
"""


def small_cell(folder: Path) -> Path:
    """The built-in load-manipulation cell with two of its places and two calibration runs."""
    text = (BUILT_IN / "load-manipulation.toml").read_text()
    text = re.sub(r"places = \[\[.*?\]\]\n", "places = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0], [-0.8, 0.6, 1.1, 0.0, 0.6, 0.0]]\n",
                  text, flags=re.S)
    text = text.replace("runs = 10", "runs = 2").replace("time = 3.3", "time = 1.2")
    path = folder / "cell.toml"
    path.write_text(text)
    assert load_scenario(path).targets.shape == (2, 6)
    return path


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    return small_cell(tmp_path_factory.mktemp("cell"))


@pytest.fixture(scope="module")
def commissioned(cell, tmp_path_factory):
    out = tmp_path_factory.mktemp("commissioned")
    assert cli.main(["-q", "commission", str(cell), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def manual(cell, tmp_path_factory):
    out = tmp_path_factory.mktemp("manual")
    assert cli.main(["-q", "teach", str(cell), "--out", str(out)]) == 0
    assert cli.main(["-q", "calibrate", str(cell), "--reference", str(out / "reference.csv"), "--out", str(out)]) == 0
    return out


def test_commission_gives_the_thresholds_of_the_manual_steps_bit_for_bit(commissioned, manual):
    assert (commissioned / "reference.csv").read_bytes() == (manual / "reference.csv").read_bytes()
    one, other = (json.loads((d / "thresholds.json").read_text()) for d in (commissioned, manual))
    for key in ("thresholds", "force_threshold", "monitored", "peak_costs", "false_alarm_rate", "force", "advice"):
        assert one[key] == other[key], key
    assert one["runs"] == 2 and all(v > 0 for v in one["thresholds"])


def test_commission_says_each_steps_numbers_and_the_report_shows_them(cell, tmp_path, capsys):
    """Each step's line on the command line carries its numbers, checked against the files it
    wrote; commissioning.md and commissioning.html show them, and the calibration's per-channel
    table holds thresholds.json's thresholds."""
    code, out, err = run(capsys, "commission", cell, "--out", tmp_path / "out")
    assert code == 0, err
    folder = tmp_path / "out"
    q, _ = read_reference(folder / "reference.csv")
    thresholds = json.loads((folder / "thresholds.json").read_text())
    check = json.loads((folder / "reference-check.json").read_text())
    far = thresholds["false_alarm_rate"]
    said = dict(re.findall(r"^step \d \(([\w-]+)\): (.*)$", out, re.M))
    assert said["teach"] == f"passed: {len(q)} samples, {len(q) * 0.008:.2f} s at 125 Hz"
    assert said["force"].startswith(f"passed: the cell's direction explains R² {check['detector_direction_r2']:.3f}")
    assert said["check-reference"].startswith("passed: monitor " + ", ".join(
        f"J{j['joint']}" for j in check["joints"] if j["monitored"]))
    assert said["calibrate"] == (f"passed: 2 nominal cycles; false alarms in {100 * far['cycles']:.0f} % of them, at most "
                                 f"{100 * far['cycles_upper_95']:.0f} % (95 % upper bound)")
    size = (folder / "KaMdtwDetector.fmu").stat().st_size
    assert said["package"] == f"passed: 0 problems (fmpy), {size / 1024:.0f} KiB"
    assert out.splitlines()[-1] == f"report: {folder / 'commissioning.md'} (and commissioning.html)"
    md, page = (folder / "commissioning.md").read_text(), (folder / "commissioning.html").read_text()
    for name in ("teach", "force", "check-reference", "calibrate", "package"):
        numbers = said[name].removeprefix("passed: ")
        assert f"**In numbers:** {numbers}." in md
        import html
        assert f"<b>In numbers:</b> {html.escape(numbers)}." in page
    for k, value in enumerate(thresholds["thresholds"], 1):
        assert re.search(rf"^\| J{k} \| {value:.4g} \| ", md, re.M)
        assert f"<td>J{k}</td><td>{value:.4g}</td>" in page
    assert f"| task force | {thresholds['force_threshold']:.4g} |" in md
    assert "![force](force.png)" in md and (folder / "force.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert page.count('src="data:image/png;base64,') == 3       # force.png, reference.png, calibration.png inline


def test_the_report_covers_every_step_and_the_package_carries_the_thresholds(commissioned):
    report = (commissioned / "commissioning.md").read_text()
    statuses = re.findall(r"^## Step (\d): ([\w-]+) \((\w+)\)$", report, re.M)
    assert statuses == [("1", "identify", "skipped"), ("2", "teach", "passed"), ("3", "force", "passed"),
                        ("4", "check-reference", "passed"), ("5", "calibrate", "passed"), ("6", "package", "passed")]
    assert "**Commissioned:**" in report and "Not run" not in report
    for name in ("reference.csv", "reference-check.json", "reference.png", "thresholds.json", "calibration.png",
                 "KaMdtwDetector.fmu"):
        assert f"`{name}`" in report and (commissioned / name).is_file()
    assert "![calibration](calibration.png)" in report
    assert (commissioned / "calibration.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "95 % upper bound" in report and "R² 0.9" in report
    fmu = commissioned / "KaMdtwDetector.fmu"
    assert validate_fmu(str(fmu)) == []
    start = {v.name: v.start for v in read_model_description(str(fmu)).modelVariables}
    thresholds = json.loads((commissioned / "thresholds.json").read_text())
    for k, value in enumerate(thresholds["thresholds"], 1):
        assert float(start[f"joint[{k}].threshold"]) == pytest.approx(value, rel=1e-12)
    assert float(start["force.threshold"]) == pytest.approx(thresholds["force_threshold"], rel=1e-12)


# what a previous commissioning of another cell left in the folder (and a robot.toml, which stays)
STALE = {"robot.toml": "[robot]\n", "commissioning.html": "<p>Commissioned</p>\n", "force.png": "old",
         "thresholds.json": '{"thresholds": [27.3, 1, 1, 1, 1, 1]}\n',
         "threshold-profile.csv": "from_index,threshold_J1\n0,27.3\n", "calibration.png": "old",
         "reference-check.json": "{}\n", "KaMdtwDetector.fmu": "old FMU",
         "commissioning.md": "**Commissioned:** every step run passed its check.\n"}


def stale_folder(out: Path) -> Path:
    out.mkdir(parents=True)
    for name, text in STALE.items():
        (out / name).write_text(text)
    (out / "run1").mkdir()                      # a monitored run: not the commissioning's
    (out / "run1" / "summary.txt").write_text("kept")
    return out


def test_a_failing_check_stops_at_its_step_with_one_error_line_and_the_partial_report(tmp_path, capsys):
    cell = tmp_path / "upright.toml"
    cell.write_text(UPRIGHT)
    stale_folder(tmp_path / "out")
    code, out, err = run(capsys, "-q", "commission", cell, "--out", tmp_path / "out")
    assert code == 1
    (line,) = err.strip().splitlines()
    assert line.startswith("kamdtw commission: error: step 4 (check-reference): no joint can see the task's force")
    assert 'lever_mode = "residual"' in line
    report = (tmp_path / "out" / "commissioning.md").read_text()
    assert re.findall(r"^## Step (\d): ([\w-]+) \((\w+)\)$", report, re.M) == [
        ("1", "identify", "skipped"), ("2", "teach", "passed"), ("3", "force", "passed"),
        ("4", "check-reference", "failed")]
    assert "**Stopped at step 4 (check-reference):**" in report and "calibrate, package" in report
    assert (tmp_path / "out" / "reference.csv").is_file() and not (tmp_path / "out" / "thresholds.json").exists()
    # no file of the previous commissioning stands beside this one's
    assert sorted(os.listdir(tmp_path / "out")) == ["commissioning.html", "commissioning.md", "fmus", "force.png",
                                                    "reference-check.json", "reference.csv", "reference.png",
                                                    "robot.toml", "run1"]
    assert (tmp_path / "out" / "run1" / "summary.txt").read_text() == "kept"


@pytest.mark.parametrize("when", ["in its work", "as it starts"])
def test_an_interrupted_commission_says_where_and_leaves_no_file_of_the_previous_one(cell, tmp_path, capsys,
                                                                                    monkeypatch, when):
    out = stale_folder(tmp_path / "out")
    seen = []
    if when == "in its work":
        def interrupted(*args, **kwargs):
            seen.append((out / "commissioning.md").read_text())       # what a run killed here would leave
            raise KeyboardInterrupt
        monkeypatch.setattr(guided, "calibrate", interrupted)
    else:                   # Ctrl-C just after the report says the step runs
        real_write_report = guided.write_report

        def write_report(result):
            written = real_write_report(result)
            if result.running == "calibrate":
                seen.append(written.read_text())
                raise KeyboardInterrupt
            return written
        monkeypatch.setattr(guided, "write_report", write_report)
    code, stdout, err = run(capsys, "commission", cell, "--out", out)
    assert code == 130
    assert err.splitlines()[-1] == (f"kamdtw commission: interrupted at step 5 (calibrate); {out / 'commissioning.md'} "
                                    "says so: the folder is not a commissioned cell")
    assert "**Running step 5 (calibrate):** the files in this folder are not a commissioned cell" in seen[0]
    report = (out / "commissioning.md").read_text()
    assert re.findall(r"^## Step (\d): ([\w-]+) \((\w+)\)$", report, re.M) == [
        ("1", "identify", "skipped"), ("2", "teach", "passed"), ("3", "force", "passed"),
        ("4", "check-reference", "passed"), ("5", "calibrate", "interrupted")]
    assert "**Interrupted at step 5 (calibrate):** the files in this folder are not a commissioned cell" in report
    assert "Commissioned" not in report and "package (the run was interrupted)" in report
    assert sorted(os.listdir(out)) == ["commissioning.html", "commissioning.md", "fmus", "force.png",
                                       "reference-check.json", "reference.csv", "reference.png", "robot.toml", "run1"]
    # nothing to package: the thresholds of the previous commissioning are gone, not paired with the new reference
    code, _, err = run(capsys, "package", cell, "--reference", out / "reference.csv", "--thresholds",
                       out / "thresholds.json", "--out", out / "KaMdtwDetector.fmu")
    assert code == 1 and "does not exist (run kamdtw calibrate)" in err


def test_ctrl_c_to_a_running_commission_is_reported(cell, tmp_path):
    """A real SIGINT to `kamdtw commission` while it calibrates (many runs, so it is still at it)."""
    many = tmp_path / "many.toml"
    many.write_text(Path(cell).read_text().replace("runs = 2", "runs = 50"))
    out = stale_folder(tmp_path / "out")
    process = subprocess.Popen([sys.executable, "-m", "harness.cli", "commission", str(many), "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(6000):           # a guard, no timing: the step shows after teach
            if "**Running step 5 (calibrate)" in _text(out / "commissioning.md"):
                break
            assert process.poll() is None, process.communicate()
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=600)
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert err.splitlines()[-1].startswith("kamdtw commission: interrupted at step 5 (calibrate)")
    report = (out / "commissioning.md").read_text()
    assert "**Interrupted at step 5 (calibrate):**" in report and "## Step 5: calibrate (interrupted)" in report
    assert not {"thresholds.json", "threshold-profile.csv", "KaMdtwDetector.fmu"} & set(os.listdir(out))


def _text(path: Path) -> str:
    try:
        return path.read_text()
    except FileNotFoundError:
        return ""


def test_an_identification_too_noisy_stops_at_step_1(cell, tmp_path, capsys):
    code, out, err = run(capsys, "-q", "commission", cell, "--out", tmp_path / "out", "--identify",
                         "--identify-noise", 20)
    assert code == 1
    (line,) = err.strip().splitlines()
    assert re.match(r"kamdtw commission: error: step 1 \(identify\): joint \d's axis fits .* rms residual of [\d.]+ mm, "
                    r"above the tolerance of 1 mm", line)
    report = (tmp_path / "out" / "commissioning.md").read_text()
    assert "## Step 1: identify (failed)" in report and "## Step 2" not in report
    assert not (tmp_path / "out" / "robot.toml").exists() and not (tmp_path / "out" / "reference.csv").exists()


@pytest.mark.parametrize("noise,message", [("-1", "-1 is out of range [0, 100] mm"),
                                           ("nan", "nan is not a finite number"),
                                           ("1e9", "1e9 is out of range [0, 100] mm")])
def test_an_identify_noise_out_of_range_is_a_usage_error_in_the_unit_typed(cell, tmp_path, capsys, noise, message):
    """--identify-noise is checked as identify-dh's --noise is, in mm as typed, before anything runs:
    the folder's previous commissioning stays (it was removed, then step 1 failed naming the noise
    in metres: "-0.001 m")."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "commissioning.md").write_text("the previous commissioning\n")
    with pytest.raises(SystemExit) as exit_:
        cli.main(["commission", str(cell), "--out", str(out), "--identify", "--identify-noise", noise])
    assert exit_.value.code == 2
    assert f"kamdtw commission: error: argument --identify-noise: {message}" in capsys.readouterr().err
    assert os.listdir(out) == ["commissioning.md"]
    assert (out / "commissioning.md").read_text() == "the previous commissioning\n"


def _true_levers(q: np.ndarray, com) -> np.ndarray:
    """Pinocchio's |J_v^T f| of the VP-6242 at the payload's centre of mass for its weight."""
    robot = load_robot("vp6242")
    data = robot.model.createData()
    levers = np.empty_like(q)
    for i, qi in enumerate(q):
        J = pin.computeFrameJacobian(robot.model, data, qi, robot.tcp_frame, pin.LOCAL_WORLD_ALIGNED)
        r = data.oMf[robot.tcp_frame].rotation @ np.asarray(com)
        Jv = J[:3] - pin.skew(r) @ J[3:]            # the point r from the TCP: v + w x r
        levers[i] = np.abs(Jv.T @ [0.0, 0.0, -1.0])
    return levers


def test_identify_commissions_the_detector_with_a_table_whose_levers_are_the_arms(cell, tmp_path):
    scenario = load_scenario(cell)
    result = commission_cell(scenario, tmp_path, identify=True, package=False)
    assert result.ok, result.failed
    assert [s.name for s in result.steps] == list(STEPS)
    assert [s.status for s in result.steps] == ["passed"] * 5 + ["skipped"]
    assert (tmp_path / "robot.toml").is_file() and "`robot.toml`" in result.report.read_text()
    # the detector's table is the identified one, not the published one ...
    robot = scenario_robot(result.scenario)
    assert robot.dh == result.identification.chain and robot.dh != load_robot("vp6242").dh
    settings = detector_settings(result.scenario, robot)
    assert settings != detector_settings(scenario, scenario_robot(scenario))
    # ... and its levers at the payload along the taught cycle are the arm's
    q, _ = read_reference(result.reference)
    levers = lever_lengths(settings.chain(), q, settings.force, 0)
    true = _true_levers(q, scenario.payload_com)
    assert np.abs(levers - true).max() < IDENTIFY_TOLERANCE and true.max() > 0.2
    assert len(json.loads((tmp_path / "thresholds.json").read_text())["thresholds"]) == 6


def test_estimate_force_calibrates_as_calibrate_estimate_force_and_its_false_alarms_stop_it(cell, manual, tmp_path,
                                                                                           capsys):
    # margin 1 with two runs: left out in turn, the run with the higher peak exceeds the other's,
    # so at least half of the held-out cycles alarm, more than the 20 % the check allows
    tight = tmp_path / "tight.toml"
    tight.write_text(re.sub(r"^margin = [0-9.]+", "margin = 1.0", Path(cell).read_text(), flags=re.M))
    assert load_scenario(tight).margin == 1.0
    code, out, err = run(capsys, "-q", "commission", tight, "--out", tmp_path / "one", "--estimate-force")
    assert code == 1
    (line,) = err.strip().splitlines()
    said = re.fullmatch(r"kamdtw commission: error: step 5 \(calibrate\): (\d+) % of the held-out nominal cycles raise "
                        r"a false alarm, more than 20 %: give \[calibrate\] more runs or a larger margin", line)
    assert said
    code, _, err = run(capsys, "-q", "calibrate", tight, "--reference", tmp_path / "one" / "reference.csv", "--out",
                       tmp_path / "other", "--estimate-force")
    assert code == 0, err
    one, other = (json.loads((tmp_path / d / "thresholds.json").read_text()) for d in ("one", "other"))
    assert one["force_estimated"] and one["force"] != [0.0, 0.0, -1.0]
    for key in ("thresholds", "force_threshold", "peak_costs", "force", "force_frame", "false_alarm_rate"):
        assert one[key] == other[key], key
    assert int(said.group(1)) == round(100 * one["false_alarm_rate"]["cycles"]) and one["false_alarm_rate"]["cycles"] >= 0.5
    report = (tmp_path / "one" / "commissioning.md").read_text()
    assert "used (--estimate-force)" in report and "## Step 5: calibrate (failed)" in report
    assert "## Step 6" not in report and not (tmp_path / "one" / "KaMdtwDetector.fmu").exists()
    # the cell's own margin passes the check, and commission then calibrates as calibrate does
    code, out, err = run(capsys, "-q", "commission", cell, "--out", tmp_path / "loose", "--estimate-force",
                         "--max-false-alarms", 1.0)
    assert code == 0, err
    code, _, err = run(capsys, "-q", "calibrate", cell, "--reference", manual / "reference.csv", "--out",
                       tmp_path / "manual", "--estimate-force")
    assert code == 0, err
    loose, by_hand = (json.loads((tmp_path / d / "thresholds.json").read_text()) for d in ("loose", "manual"))
    for key in ("thresholds", "force_threshold", "peak_costs", "force", "force_frame", "false_alarm_rate"):
        assert loose[key] == by_hand[key], key
    assert (tmp_path / "loose" / "KaMdtwDetector.fmu").is_file()
