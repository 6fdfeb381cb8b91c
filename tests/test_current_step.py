"""A +4 A, 0.2 s step on J2's current in a held-out nominal UR10e log at 100 Hz, through the CLI with
the cells' defaults (taught on one co-simulated run, calibrated on two, the step added to a third's
logged current, as a collision's first contact shows in a real log): detected within 3 samples,
on J2, and the same log without it raises no alarm. Oracle: the step's known interval."""
import textwrap

import numpy as np
import pytest

from harness import cli
from harness.commission.cell.cell_fmus import make_cell, run_cell
from harness.commission.cell.scenario_program import build_program, varied_timing
from harness.commission.logs.recording import read_recording
from harness.commission.cell.scenario import parse_scenario
from harness.commission.steps.sources import nominal_scenario
from test_recordings import write_ur_csv

CELL = textwrap.dedent("""
    name = "ur10e at 100 Hz"
    [cell]
    robot = "ur10e"
    step = 0.01
    noise = 0.05
    [task]
    kind = "load-manipulation"
    pick = [0.0, -1.3, 1.6, -1.87, -1.57, 0.0]
    places = [[1.0, -1.1, 1.3, -1.77, -1.57, 0.0], [-0.9, -1.5, 1.9, -1.97, -1.57, 0.0]]
""")
LOG_CELL = textwrap.dedent("""
    name = "ur10e logs"
    [cell]
    robot = "ur10e"
    [detector]
    window = "0.5 s"
    [recording]
    preset = "ur-csv"
""")
J2_CURRENT = 1 + 6 + 6 + 1      # UR's CSV: time, q1..6, qd1..6, current1..6: J2's current


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    work = tmp_path_factory.mktemp("ur10e")
    scenario = parse_scenario(CELL, "ur10e.toml")
    cell = make_cell(scenario, work / "sim")
    rng, nominal = np.random.default_rng(5), nominal_scenario(scenario)
    out = {"teach": run_cell(cell, build_program(nominal)[0], seed=11, label="teach")}
    for i in range(3):
        varied = scenario.targets + rng.uniform(-0.05, 0.05, scenario.targets.shape)
        out[f"nominal{i + 1}"] = run_cell(cell, build_program(nominal, varied, varied_timing(scenario, rng))[0],
                                          seed=20 + i, label="nominal")
    return work, {name: write_ur_csv(work / f"{name}.csv", rec, cell.robot, t0=0.0) for name, rec in out.items()}


def replay(cell, out, log, name):
    assert cli.main(["-q", "replay", str(log), str(cell), "--reference", str(out / "reference.csv"), "--thresholds",
                     str(out / "thresholds.json"), "--out", str(out / name)]) == 0
    return read_recording(out / name / "recording.csv")


def test_a_4_ampere_step_on_j2_is_detected_within_3_samples_on_j2(logs, capsys):
    work, files = logs
    cell, out = work / "cell.toml", work / "cell"
    cell.write_text(LOG_CELL)
    assert cli.main(["-q", "teach", str(cell), "--recording", str(files["teach"]), "--out", str(out)]) == 0
    assert cli.main(["-q", "calibrate", str(cell), "--reference", str(out / "reference.csv"), "--recording",
                     str(files["nominal1"]), str(files["nominal2"]), "--out", str(out)]) == 0
    held = np.loadtxt(files["nominal3"], delimiter=",")
    t = held[:, 0]
    start = t[len(t) // 2]                      # mid-run, the arm moving
    inside = (t >= start - 1e-9) & (t < start + 0.2 - 1e-9)
    held[inside, J2_CURRENT] += 4.0
    stepped = work / "step.csv"
    stepped.write_text("".join(",".join(repr(float(v)) for v in row) + "\n" for row in held))

    clean = replay(cell, out, files["nominal3"], "nominal")
    assert not np.any(clean.extra["alarm"] > 0)                 # the held-out nominal run: no alarm
    rec = replay(cell, out, stepped, "step")
    alarm = rec.extra["alarm"] > 0
    first = int(np.flatnonzero(alarm)[0])
    delay = int(round((rec.time[first] - start) / 0.01))
    joints = [k for k in range(1, 7) if rec.extra[f"joint[{k}].alarm"][first] > 0]
    with capsys.disabled():
        print(f"\n+4 A, 0.2 s on J2's current (UR10e, 100 Hz, the cells' defaults): detected after {delay} "
              f"sample(s), first on J{', J'.join(map(str, joints))}"
              f"{' and the task force' if rec.extra['force.alarm'][first] > 0 else ''}")
    assert 0 <= delay <= 3 and 2 in joints
    assert not np.any(alarm & ~((rec.time >= start - 1e-9) & (rec.time < start + 0.2 + 0.5)))   # none outside
