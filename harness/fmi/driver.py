"""Drive an FMU from Python one communication step at a time (the harness's FMI master).

A thin layer over fmpy's FMU2Slave: variables by name, start values applied before
initialization, and the FMU's log messages collected (and raised with the error they explain).
"""
from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

if TYPE_CHECKING:
    import os

    from numpy.typing import ArrayLike

INT_MIN, INT_MAX = -2**31, 2**31 - 1      # fmi2Integer is a C int
STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


class FmuError(RuntimeError):
    """An FMU call failed; the message carries what the FMU logged."""


@dataclass
class LogMessage:
    """One message an FMU logged: its status (OK, Warning, ...), category and text, and who logged it."""
    status: str
    category: str
    message: str
    instance: str = ""      # the instance that logged it (cosimulate: robot, twin, detector)


def _integer(model: str, name: str, value) -> int:
    """An fmi2Integer is a C int: a larger value would silently wrap to another one."""
    number = int(value)
    if not INT_MIN <= number <= INT_MAX:
        raise FmuError(f"{model}: {name} = {number} is outside the fmi2Integer range [{INT_MIN}, {INT_MAX}]")
    return number


@dataclass
class MessageCollector:
    """What collect_messages yields: every message logged inside its block, in order."""
    messages: list = field(default_factory=list)
    logging_on: bool = False             # instances made inside the block log every category
    on_message: Callable[[LogMessage], object] | None = None     # called with each LogMessage as it arrives


_collectors: list[MessageCollector] = []


@contextmanager
def collect_messages(logging_on: bool = False,
                     on_message: Callable[[LogMessage], object] | None = None) -> Iterator[MessageCollector]:
    """Collect the messages of every Fmu (whoever made it) logged inside the block, e.g. for a
    command line to show the FMUs' warnings; logging_on turns on the log categories of the
    instances made inside it (informative events too)."""
    collector = MessageCollector(logging_on=logging_on, on_message=on_message)
    _collectors.append(collector)
    try:
        yield collector
    finally:
        _collectors.remove(collector)


@dataclass
class Fmu:
    """One instance of an FMU file, ready to step after construction."""
    path: os.PathLike | str
    start_values: dict = field(default_factory=dict)
    instance_name: str = "instance"
    start_time: float = 0.0
    logging_on: bool = False

    def __post_init__(self):
        self.messages: list[LogMessage] = []
        self.model_description = read_model_description(str(self.path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self._tmp = tempfile.mkdtemp(prefix="kamdtw-fmu-")
        self._unzipped = extract(str(self.path), self._tmp)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        cs = self.model_description.coSimulation
        self.slave = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self._unzipped,
                               modelIdentifier=cs.modelIdentifier, instanceName=self.instance_name)
        self.time = self.start_time
        self._instantiated = False
        try:
            logging_on = self.logging_on or any(c.logging_on for c in _collectors)
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
            self._instantiated = True
            self.slave.setupExperiment(startTime=self.start_time)
            self.slave.enterInitializationMode()
            self.set(self.start_values)
            self.slave.exitInitializationMode()
        except Exception as exc:
            self.close(terminate=False)
            raise self._error(exc) from None

    # -- logging
    def _log(self, env, instance, status, category, message):
        logged = LogMessage(STATUS[status] if 0 <= status < len(STATUS) else str(status),
                            (category or b"").decode(errors="replace"), (message or b"").decode(errors="replace"),
                            self.instance_name)
        self.messages.append(logged)
        for collector in _collectors:
            collector.messages.append(logged)
            if collector.on_message is not None:
                collector.on_message(logged)

    def _error(self, exc: Exception) -> FmuError:
        logged = [m.message for m in self.messages if m.status in ("Error", "Fatal")]
        return FmuError("; ".join(logged) if logged else str(exc))

    # -- variables
    def _vr(self, name: str):
        try:
            v = self.variables[name]
        except KeyError:
            raise KeyError(f"{self.model_description.modelName} has no variable {name!r}") from None
        return v.valueReference, v.type

    def set(self, values: dict) -> None:
        """Set variables by name ({name: value}), each kind in one call."""
        groups: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            vr, kind = self._vr(name)
            if kind in ("Integer", "Enumeration"):
                value = _integer(self.model_description.modelName, name, value)
            groups.setdefault(kind, ([], []))
            groups[kind][0].append(vr)
            groups[kind][1].append(value)
        try:
            for kind, (vrs, vals) in groups.items():
                if kind == "Real":
                    self.slave.setReal(vrs, [float(v) for v in vals])
                elif kind in ("Integer", "Enumeration"):
                    self.slave.setInteger(vrs, vals)
                elif kind == "Boolean":
                    self.slave.setBoolean(vrs, [bool(v) for v in vals])
                else:
                    self.slave.setString(vrs, [str(v) for v in vals])
        except Exception as exc:
            raise self._error(exc) from None

    def get(self, names: Iterable[str]) -> dict:
        """{name: value} of the named variables now."""
        out = {}
        by_kind: dict[str, list] = {}
        for name in names:
            vr, kind = self._vr(name)
            by_kind.setdefault(kind, []).append((name, vr))
        getters = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                   "Enumeration": self.slave.getInteger, "Boolean": self.slave.getBoolean,
                   "String": self.slave.getString}
        for kind, pairs in by_kind.items():
            values = getters[kind]([vr for _, vr in pairs])
            out.update({name: value for (name, _), value in zip(pairs, values)})
        return out

    def do_step(self, step_size: float) -> None:
        """One fmi2DoStep of step_size s from the current time; FmuError (with the log) if it fails."""
        try:
            self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=step_size)
        except Exception as exc:
            raise self._error(exc) from None
        self.time += step_size

    def warnings(self) -> list[str]:
        """The warnings this instance logged, in order."""
        return [m.message for m in self.messages if m.status == "Warning"]

    def terminate(self) -> None:
        """fmi2Terminate: the FMU finishes what the end of a simulation finishes."""
        if getattr(self, "_instantiated", False) and not getattr(self, "_terminated", False):
            self._terminated = True
            try:
                self.slave.terminate()
            except Exception as exc:
                raise self._error(exc) from None

    def close(self, terminate: bool = True) -> None:
        """Free the instance, after fmi2Terminate unless terminate is False. A simulation that did
        not run to its end (an error, Ctrl-C) must not be terminated: fmi2Terminate would finish it
        as if it had completed (an open teach phase would write its partial reference), while
        fmi2FreeInstance may be called in any state. An error of this fmi2Terminate (in a state that
        has none to end) is only in messages: a run that ends teach by it calls terminate() first."""
        if getattr(self, "_instantiated", False):
            if terminate:
                try:
                    self.terminate()
                except FmuError:
                    pass
            self.slave.freeInstance()
            self._instantiated = False
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(terminate=exc_type is None)


def run_fmu(path: os.PathLike | str, inputs: dict[str, ArrayLike], outputs: Iterable[str], *,
            start_values: dict | None = None, step_size: float = 0.008, step_sizes: ArrayLike | None = None,
            instance_name: str = "instance") -> dict:
    """Step an FMU through a table of inputs: one doStep per row.

    inputs: {variable: array (N,)}; outputs: variable names read after each step. step_sizes (N,)
    gives uneven communication steps (else step_size for all). Returns {name: array (N,)} plus
    ``time`` (the communication point after each step) and the FMU's log ``messages``."""
    import numpy as np
    columns = {name: np.asarray(values) for name, values in inputs.items()}
    lengths = {len(v) for v in columns.values()}
    if len(lengths) > 1:
        raise ValueError(f"inputs have different lengths: {sorted(lengths)}")
    n = lengths.pop() if lengths else (len(step_sizes) if step_sizes is not None else 0)
    steps = np.full(n, float(step_size)) if step_sizes is None else np.asarray(step_sizes, dtype=float)
    if len(steps) != n:
        raise ValueError(f"step_sizes has {len(steps)} entries for {n} input rows")
    outputs = list(outputs)
    table = {name: [] for name in outputs}
    times = []
    with Fmu(path, start_values=start_values or {}, instance_name=instance_name) as fmu:
        for i in range(n):
            fmu.set({name: column[i].item() for name, column in columns.items()})
            fmu.do_step(float(steps[i]))
            times.append(fmu.time)
            for name, value in fmu.get(outputs).items():
                table[name].append(value)
        fmu.terminate()             # what the end of the run finishes (an open teach phase) is in the messages
        messages = list(fmu.messages)
    result = {name: np.array(values) for name, values in table.items()}
    result["time"] = np.array(times)
    result["messages"] = messages
    return result
