"""fmi2SetDebugLogging as FMI 2.0 says: with logging on, only the messages of the categories listed
(all where none is) reach the logger, one category per kind of status (logEvents: OK messages,
logStatusWarning, logStatusError); with logging off, warnings and errors only. An unknown category
is a warning naming it, the others applied."""
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import fmi2False, fmi2String, fmi2True, fmi2Warning

from conftest import raw_slave

EVENT, WARNING, ERROR = "matcher: ", "collision.link = 99 is not a link", "fmi2DoStep is not allowed in state"


def set_debug_logging(slave, on: bool, categories) -> int:
    listed = (fmi2String * max(1, len(categories)))(*[c.encode() for c in categories])
    return slave.dll.fmi2SetDebugLogging(slave.component, fmi2True if on else fmi2False, len(categories), listed)


def logged(fmu_dir, on: bool, categories, instantiated_on: bool = False) -> tuple[set, list]:
    """Which kinds of message reach the logger: an error (a step before initialization) and a
    warning (an unknown collision.link) of the robot, an event of the detector (its matcher at
    initialization); and what fmi2SetDebugLogging itself said."""
    kinds, said = set(), []
    for model in ("RobotDynamics", "KaMdtwDetector"):
        messages = []
        slave = raw_slave(fmu_dir / f"{model}.fmu", messages, "log")
        if instantiated_on:
            set_debug_logging(slave, True, [])
        assert set_debug_logging(slave, on, categories) == (fmi2Warning if "logAll" in categories else 0)
        said += messages
        messages.clear()
        slave.dll.fmi2DoStep(slave.component, 0.0, 0.008, fmi2True)
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        if model == "RobotDynamics":
            variables = read_model_description(str(fmu_dir / f"{model}.fmu")).modelVariables
            slave.setInteger([next(v.valueReference for v in variables if v.name == "collision.link")], [99])
            slave.doStep(0.0, 0.008)
        kinds |= {kind for kind, text in (("event", EVENT), ("warning", WARNING), ("error", ERROR))
                  if any(text in m for m in messages)}
        slave.terminate()
        slave.freeInstance()
    return kinds, said


@pytest.mark.parametrize("on,categories,kinds", [
    (True, [], {"event", "warning", "error"}),
    (True, ["logStatusError"], {"error"}),
    (True, ["logStatusWarning"], {"warning"}),
    (True, ["logEvents", "logStatusError"], {"event", "error"}),
    (False, [], {"warning", "error"}),                  # as instantiated with loggingOn = fmi2False
    (False, ["logStatusWarning"], {"event", "error"}),  # off: the categories listed, the others as they were
])
def test_only_the_categories_switched_on_reach_the_logger(fmu_dir, on, categories, kinds):
    assert logged(fmu_dir, on, categories, instantiated_on=True)[0] == kinds


def test_an_unknown_category_is_a_warning_and_the_others_apply(fmu_dir):
    kinds, said = logged(fmu_dir, True, ["logStatusError", "logAll"])
    assert kinds == {"error"}
    for model in ("RobotDynamics", "KaMdtwDetector"):
        assert (f"fmi2SetDebugLogging: categories[1] = 'logAll' is not a log category of {model} "
                "(logEvents, logStatusWarning, logStatusError): ignored") in said
