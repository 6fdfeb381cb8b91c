"""The README's main command: RobotDynamics -> KaMdtwDetector co-simulation of the VP-6242 cell.
Its claims hold: no false alarm on other place positions, an alarm shortly after an injected
collision and none before it; the taught reference was written by the FMU."""
import re

import numpy as np
import pytest

from harness.commission.steps.demo import run_demo

from harness.detect.reference import read_reference

COLLISION_TIME = 3.3   # the built-in scenario's collision


def test_demo_cell_claims(tmp_path, capsys):
    demo = run_demo(out_dir=tmp_path, seed=1)
    assert demo.reference == tmp_path / "reference.csv" and demo.scenario.seed == 1
    q, dev = read_reference(demo.reference)
    assert len(q) == 1560                                                   # the whole taught cycle
    thresholds = demo.calibration.thresholds
    assert min(thresholds) > 0 and demo.calibration.force_threshold > 0    # residuals and task force, all watched
    assert not demo.other_places.recording["alarm"].any()
    assert demo.other_places.report.summary_data.false_alarm_samples == 0
    out = demo.collision.recording
    alarm_times = out["time"][out["alarm"]]
    assert len(alarm_times) > 0 and alarm_times.min() > COLLISION_TIME     # nothing before the hit
    [hit] = demo.collision.report.summary_data.anomalies
    assert hit["detected"] and hit["delay"] < 0.1                          # detected within 100 ms
    for run in ("collision", "other-places"):
        for name in ("report.html", "summary.txt", "signals.png", "cost.png", "match.png", "recording.csv"):
            assert (tmp_path / run / name).stat().st_size > 0, (run, name)
    html = (tmp_path / "collision" / "report.html").read_text()
    # self-contained: the three figures inline, Bokeh's JavaScript inline, nothing fetched
    assert html.count('<img alt="') == 3 and html.count('src="data:image/png;base64,') == 3
    assert not re.search(r"<(script|link)\b[^>]*\b(src|href)=", html) and "Bokeh" in html
    assert "alarm after" in capsys.readouterr().out


def test_nominal_from_a_twin_robot_matches_the_nominal_model(tmp_path):
    # The paper's way: nominal torques from a second robot running the program without payload.
    from harness.fmi.build import build_fmu
    from harness.sim.cosim import cosimulate
    from harness.tasks.load_manipulation import load_manipulation
    from harness.model.robots import load_robot
    from harness.sim.servo import design_gains
    from harness.commission.cell.scenario import load_scenario
    cell = load_scenario("load-manipulation")
    PICK, PLACES = cell.pick, cell.targets
    robot = load_robot("vp6242")
    params = robot.fmu_parameters(design_gains(robot)[0], **{"payload.mass": 2.0})
    program = load_manipulation(PICK, PLACES[:1], 0.008)
    rf, df = build_fmu("RobotDynamics", tmp_path), build_fmu("KaMdtwDetector", tmp_path)
    model = cosimulate(rf, df, program, params, robot.dh_parameters())
    twin = cosimulate(rf, df, program, params, robot.dh_parameters(), nominal="twin")
    carrying = program.events["payload.attached"]
    dev_model = model.joints("joint[k].tau") - model.joints("joint[k].tauNominal")
    dev_twin = twin.joints("joint[k].tau") - twin.joints("joint[k].tauNominal")
    # The nominal model removes everything but the load exactly; the twin leaves the servo's
    # transients of a slightly different motion (the paper's way has them too), so compare the
    # load's effect on joint 2: the same while carrying, small (median) otherwise.
    load_model, load_twin = np.abs(dev_model[carrying, 1]).mean(), np.abs(dev_twin[carrying, 1]).mean()
    assert load_model > 5.0 and load_twin == pytest.approx(load_model, rel=0.1)
    assert np.abs(dev_model[~carrying, 1]).max() < 1e-6
    assert np.median(np.abs(dev_twin[~carrying, 1])) < 0.1 * load_model
