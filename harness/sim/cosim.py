"""Co-simulation master: RobotDynamics -> KaMdtwDetector at a controller's communication step.

As libcosim splits an execution, the master loop, its manipulators and its observers are apart:

- the loop (cosimulate) sets the robot's inputs (the program's references and events), steps the
  robot FMU, passes its joint angles, measured torques and nominal torques to the detector FMU,
  and steps that. The nominal torques come from the robot FMU's nominal model
  (``nominal="model"``) or, as in the paper, from a second robot instance running the same
  program without payload and contact (``nominal="twin"``);
- a manipulator overrides robot inputs before a step (an anomaly: harness.sim.anomalies);
- an observer sees every variable's value after a step, by its FMU name; RunRecorder records the
  ones it is given into a RunRecord, which cosimulate returns.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.driver import Fmu
from ..fmi.record import FMU_TIME, JOINT, RunRecord, joint_names
from ..fmi.variables import DETECTOR, ROBOT
from .programs import Program

Value = float | int | bool


class Manipulator(Protocol):
    """Overrides robot inputs before a step (libcosim's manipulator)."""

    def robot_inputs(self, step: int, time: float) -> Mapping[str, Value]:
        """The robot inputs to set (by name) before step `step` (0-based) of the program, whose
        sample is at `time` s on the program's clock (Program.t: the controller's, which a
        jittered communication step does not move); {} to leave them as the program sets them."""


class Observer(Protocol):
    """Sees every variable after each step (libcosim's observer)."""

    def started(self, steps: int, types: Mapping[str, str]) -> None:
        """Called once before the first step: how many steps the run has, and the FMI type (Real,
        Integer, Boolean) of each variable an observer may see."""

    def step_complete(self, step: int, time: float, values: Mapping[str, Value]) -> None:
        """Called after each step with its communication point (s) and the values by FMU name: the
        robot's inputs as set and joint outputs, the detector's inputs as set (where a robot output
        of the same name differs, the twin's nominal torque, the detector's) and every output,
        and harness.fmuTime."""


_DTYPES = {"Real": float, "Integer": np.int64, "Enumeration": np.int64, "Boolean": bool}


class RunRecorder:
    """Observer recording the named variables after each step, as their FMI type's numpy type."""

    def __init__(self, names: Sequence[str]):
        self.names = list(names)
        self._columns: dict[str, np.ndarray] = {}
        self._time = np.zeros(0)

    def started(self, steps: int, types: Mapping[str, str]) -> None:
        """Allocates a column per name."""
        unknown = [name for name in self.names if name not in types]
        if unknown:
            raise KeyError(f"RunRecorder: no variable {', '.join(map(repr, unknown))} in the co-simulation")
        self._columns = {name: np.zeros(steps, _DTYPES[types[name]]) for name in self.names}
        self._time = np.zeros(steps)

    def step_complete(self, step: int, time: float, values: Mapping[str, Value]) -> None:
        """Stores the step's values."""
        self._time[step] = time
        for name, column in self._columns.items():
            column[step] = values[name]

    def record(self, messages: Sequence = ()) -> RunRecord:
        """What was recorded, as a RunRecord (with the FMUs' log messages)."""
        return RunRecord(self._time, dict(self._columns), list(messages))


class ProgressObserver:
    """Observer calling progress(done, total) now and then (about every 2 % of the steps, and at the end)."""

    def __init__(self, progress: Callable[[int, int], object]):
        self.progress = progress
        self._steps = 0

    def started(self, steps: int, types: Mapping[str, str]) -> None:
        """Notes how many steps there are."""
        self._steps = steps

    def step_complete(self, step: int, time: float, values: Mapping[str, Value]) -> None:
        """Reports progress."""
        if step + 1 == self._steps or step % max(1, self._steps // 50) == 0:
            self.progress(step + 1, self._steps)


def recorded_variables(n: int) -> list[str]:
    """What cosimulate records of a run of n joints: the robot's joint outputs (joint[k].tauNominal
    as the detector was given it: the twin's torque with nominal="twin"), its joint references
    (joint[k].qRef), every detector output, and harness.fmuTime."""
    joints = (*ROBOT.joint_output, "qRef", *DETECTOR.joint_output)
    return [name for v in joints for name in joint_names(JOINT + v, n)] + [*DETECTOR.output, FMU_TIME]


def references(program: Program, step: int) -> dict[str, Value]:
    """The program's joint references at a step, as the robot's inputs (qRef, qdRef, qddRef)."""
    n = program.q.shape[1]
    inputs: dict[str, Value] = {}
    for name, values in (("qRef", program.q), ("qdRef", program.qd), ("qddRef", program.qdd)):
        inputs.update(zip(ROBOT.joint_names(name, n), values[step]))
    return inputs


def robot_inputs(program: Program, manipulators: Sequence[Manipulator], step: int) -> dict[str, Value]:
    """The robot's inputs at a step as the master sets them: the program's references and events,
    then each manipulator's overrides in turn."""
    inputs = references(program, step)
    inputs.update({name: v[step].item() for name, v in program.events.items()})
    for manipulator in manipulators:
        inputs.update(manipulator.robot_inputs(step, float(program.t[step])))
    return inputs


def cosimulate(robot_fmu: os.PathLike | str, detector_fmu: os.PathLike | str, program: Program,
               robot_parameters: dict, detector_parameters: dict, teach: ArrayLike | None = None,
               nominal: str = "model", step_sizes: ArrayLike | None = None, seed: int | None = None,
               progress: Callable[[int, int], object] | None = None, manipulators: Sequence[Manipulator] = (),
               observers: Sequence[Observer] = ()) -> RunRecord:
    """Run a program on the robot FMU with the detector in the loop, the manipulators overriding the
    robot's inputs; returns the run's record (recorded_variables, one row per communication step).
    observers see every step too; progress(done, total) is called now and then."""
    if nominal not in ("model", "twin"):
        raise ValueError(f"nominal = {nominal!r}: 'model' (the robot FMU's nominal model) or 'twin' (a second "
                         "robot running the program without payload and contact)")
    n = program.q.shape[1]
    N = len(program.t)
    steps = np.diff(np.r_[0.0, program.t]) if step_sizes is None else np.asarray(step_sizes, float)
    times = np.cumsum(steps)
    teach = np.zeros(N, bool) if teach is None else np.asarray(teach, bool)
    robot_params = dict(robot_parameters)
    if seed is not None:
        robot_params["noise.seed"] = int(seed)
    robot_params.update(dict(zip(ROBOT.joint_names("q0", n), map(float, program.q[0]))))
    det_params = {"nJoints": n, **detector_parameters}
    robot_outputs = [name for v in ROBOT.joint_output for name in ROBOT.joint_names(v, n)]
    q_names, tau_names, nom_names = (ROBOT.joint_names(x, n) for x in ("q", "tau", "tauNominal"))
    motion_names = ROBOT.joint_names("qd", n) + ROBOT.joint_names("qdd", n)
    # force.mode 1 or 2 with velocity.source 1: the robot's joint velocities and accelerations go to the
    # detector's inputs of those names (otherwise the detector estimates them from q)
    motion_inputs = det_params.get("force.mode", 0) in (1, 2) and det_params.get("velocity.source", 0) == 1
    detector_outputs = [name for v in DETECTOR.joint_output for name in DETECTOR.joint_names(v, n)] + \
        list(DETECTOR.output)
    recorder = RunRecorder(recorded_variables(n))
    watching = [recorder, *observers] + ([ProgressObserver(progress)] if progress is not None else [])
    instances = []      # freed on the way out; terminated only after a complete run

    def instance(path, start_values, name):
        instances.append(Fmu(path, start_values=start_values, instance_name=name))
        return instances[-1]

    try:
        robot = instance(robot_fmu, robot_params, "robot")
        twin = instance(robot_fmu, {**robot_params, "noise.torque": 0.0}, "twin") if nominal == "twin" else None
        detector = instance(detector_fmu, det_params, "detector")
        types = {name: v.type for fmu in (robot, detector) for name, v in fmu.variables.items()}
        types[FMU_TIME] = "Real"
        for observer in watching:
            observer.started(N, types)
        for s in range(N):
            inputs = robot_inputs(program, manipulators, s)
            robot.set(inputs)
            robot.do_step(float(steps[s]))
            out = robot.get(robot_outputs)
            if twin is not None:        # the program's references alone: no events, no anomaly
                twin.set(references(program, s))
                twin.do_step(float(steps[s]))
                tau_nominal = list(twin.get(tau_names).values())
            else:
                tau_nominal = [out[x] for x in nom_names]
            given = {**{x: out[x] for x in q_names + tau_names}, **dict(zip(nom_names, tau_nominal)),
                     "teach": bool(teach[s]), **({x: out[x] for x in motion_names} if motion_inputs else {})}
            detector.set(given)
            detector.do_step(float(steps[s]))
            values = {**inputs, **out, **given, **detector.get(detector_outputs), FMU_TIME: float(times[s])}
            for observer in watching:
                observer.step_complete(s, float(times[s]), values)
        detector.terminate()       # ends an open teach phase (and writes its reference file)
        messages = robot.messages + detector.messages + (twin.messages if twin else [])
    except BaseException:
        # an interrupted run is not ended as if it had completed: no teach phase ends, no file is written
        for fmu in instances:
            fmu.close(terminate=False)
        raise
    for fmu in instances:
        fmu.close()
    return recorder.record(messages)
