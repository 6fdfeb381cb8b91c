"""The VP-6242 is described once, in harness.model.robots: the FMUs' start values (the built-in
robot of both variable tables) must be what that description gives, so that an FMU run with its
defaults is the arm the harness simulates and monitors."""
import tomllib
from pathlib import Path

import pytest

from harness import design_gains, load_robot

TABLES = Path(__file__).resolve().parent.parent / "modelDescription"


def table_starts(model: str, n: int) -> dict:
    with open(TABLES / f"{model}.toml", "rb") as fh:
        table = tomllib.load(fh)
    starts = {}
    for v in table["variable"]:
        if "start" not in v:
            continue
        if "[k]" in v["name"]:
            values = v["start"] if isinstance(v["start"], list) else [v["start"]] * 7
            starts.update({v["name"].replace("[k]", f"[{k + 1}]"): values[k] for k in range(n)})
        else:
            starts[v["name"]] = v["start"]
    return starts


def test_detector_defaults_are_the_vp6242_dh_table():
    robot = load_robot("vp6242")
    starts = table_starts("KaMdtwDetector", 6)
    for name, value in robot.dh_parameters().items():
        assert starts[name] == pytest.approx(value, abs=1e-15), name


def test_robot_defaults_are_the_vp6242_model_and_servo():
    robot = load_robot("vp6242")
    gains, _ = design_gains(robot, step=0.001)
    starts = table_starts("RobotDynamics", 6)
    for name, value in robot.fmu_parameters(gains).items():
        assert starts[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name     # the table keeps 12 digits
