"""Co-simulation master: RobotDynamics -> KaMdtwDetector at a controller's communication step.

Each step sets the robot's references and events, steps the robot FMU, passes its joint angles,
measured torques and nominal torques to the detector FMU, and steps that. The nominal torques come
from the robot FMU's nominal model (``nominal="model"``) or, as in the paper, from a second robot
instance running the same program without payload and contact (``nominal="twin"``).
"""
from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ..fmi.driver import Fmu
from ..fmi.variables import DETECTOR, ROBOT
from .programs import Program

DETECTOR_JOINT_OUTPUTS = DETECTOR.joint_output


def cosimulate(robot_fmu: os.PathLike | str, detector_fmu: os.PathLike | str, program: Program,
               robot_parameters: dict, detector_parameters: dict, teach: ArrayLike | None = None,
               nominal: str = "model", step_sizes: ArrayLike | None = None, seed: int | None = None,
               progress: Callable[[int, int], object] | None = None) -> dict[str, np.ndarray]:
    """Run a program on the robot FMU with the detector in the loop; returns every signal as
    arrays with one row per communication step. progress(done, total) is called now and then."""
    if nominal not in ("model", "twin"):
        raise ValueError(f"nominal = {nominal!r}: 'model' (the robot FMU's nominal model) or 'twin' (a second "
                         "robot running the program without payload and contact)")
    n = program.q.shape[1]
    N = len(program.t)
    steps = np.diff(np.r_[0.0, program.t]) if step_sizes is None else np.asarray(step_sizes, float)
    teach = np.zeros(N, bool) if teach is None else np.asarray(teach, bool)
    robot_params = dict(robot_parameters)
    if seed is not None:
        robot_params["noise.seed"] = int(seed)
    robot_params.update(dict(zip(ROBOT.joint_names("q0", n), map(float, program.q[0]))))
    det_params = {"nJoints": n, **detector_parameters}
    q_names, tau_names, nom_names, cur_names = (ROBOT.joint_names(x, n) for x in ("q", "tau", "tauNominal", "current"))
    qd_names, qdd_names = ROBOT.joint_names("qd", n), ROBOT.joint_names("qdd", n)
    # force.mode 1 with velocity.source 1: the robot's joint velocities and accelerations go to the
    # detector's inputs of those names (otherwise the detector estimates them from q)
    motion_inputs = det_params.get("force.mode", 0) == 1 and det_params.get("velocity.source", 0) == 1
    ref_names = {x: ROBOT.joint_names(x, n) for x in ("qRef", "qdRef", "qddRef")}
    det_joint = {o: DETECTOR.joint_names(o, n) for o in DETECTOR_JOINT_OUTPUTS}
    # the detector's scalar outputs under the FMU's names (its "alarm", any channel's, as "anyAlarm":
    # "alarm" is the joints' array), as run_detector returns them
    scalar_outputs = {("anyAlarm" if name == "alarm" else name): name for name in DETECTOR.output}
    det_names = [name for names in det_joint.values() for name in names] + list(scalar_outputs.values())
    rec = {key: np.zeros((N, n)) for key in ("q", "qd", "qdd", "tau", "tauNominal", "current", "qRef")}
    rec.update({o: np.zeros((N, n)) for o in DETECTOR_JOINT_OUTPUTS})
    rec.update({key: np.zeros(N) for key in scalar_outputs})
    instances = []      # freed on the way out; terminated only after a complete run

    def instance(path, start_values, name):
        instances.append(Fmu(path, start_values=start_values, instance_name=name))
        return instances[-1]

    try:
        robot = instance(robot_fmu, robot_params, "robot")
        twin = instance(robot_fmu, {**robot_params, "noise.torque": 0.0}, "twin") if nominal == "twin" else None
        detector = instance(detector_fmu, det_params, "detector")
        for s in range(N):
            refs = {**dict(zip(ref_names["qRef"], program.q[s])), **dict(zip(ref_names["qdRef"], program.qd[s])),
                    **dict(zip(ref_names["qddRef"], program.qdd[s]))}
            robot.set({**refs, **{name: v[s].item() for name, v in program.events.items()}})
            robot.do_step(float(steps[s]))
            out = robot.get(q_names + qd_names + qdd_names + tau_names + nom_names + cur_names)
            q = [out[x] for x in q_names]
            tau = [out[x] for x in tau_names]
            if twin is not None:
                twin.set(refs)
                twin.do_step(float(steps[s]))
                tau_nominal = list(twin.get(tau_names).values())
            else:
                tau_nominal = [out[x] for x in nom_names]
            detector.set({**dict(zip(q_names, q)), **dict(zip(tau_names, tau)),
                          **dict(zip(nom_names, tau_nominal)), "teach": bool(teach[s]),
                          **({x: out[x] for x in qd_names + qdd_names} if motion_inputs else {})})
            detector.do_step(float(steps[s]))
            d = detector.get(det_names)
            rec["q"][s], rec["tau"][s], rec["tauNominal"][s] = q, tau, tau_nominal
            rec["current"][s] = [out[x] for x in cur_names]
            rec["qd"][s] = [out[x] for x in qd_names]
            rec["qdd"][s] = [out[x] for x in qdd_names]
            rec["qRef"][s] = program.q[s]
            for o in DETECTOR_JOINT_OUTPUTS:
                rec[o][s] = [d[name] for name in det_joint[o]]
            for key, name in scalar_outputs.items():
                rec[key][s] = d[name]
            if progress is not None and (s + 1 == N or s % max(1, N // 50) == 0):
                progress(s + 1, N)
        detector.terminate()       # ends an open teach phase (and writes its reference file)
        messages = robot.messages + detector.messages + (twin.messages if twin else [])
    except BaseException:
        # an interrupted run is not ended as if it had completed: no teach phase ends, no file is written
        for fmu in instances:
            fmu.close(terminate=False)
        raise
    for fmu in instances:
        fmu.close()
    rec["time"] = np.cumsum(steps)
    rec["messages"] = messages
    for key in ("anyAlarm", "ready", "force.alarm"):
        rec[key] = rec[key].astype(bool)
    rec["alarm"] = rec["alarm"].astype(bool)
    return rec
