"""Co-simulation master: RobotDynamics -> KaMdtwDetector at a controller's communication step.

Each step sets the robot's references and events, steps the robot FMU, passes its joint angles,
measured torques and nominal torques to the detector FMU, and steps that. The nominal torques come
from the robot FMU's nominal model (``nominal="model"``) or, as in the paper, from a second robot
instance running the same program without payload and contact (``nominal="twin"``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .fmu import Fmu

ROBOT_EVENTS = ("payload.attached", "force.tool.x", "force.tool.y", "force.tool.z", "force.base.x", "force.base.y",
                "force.base.z", "collision.link", "collision.force.x", "collision.force.y", "collision.force.z",
                "collision.point.x", "collision.point.y", "collision.point.z")
DETECTOR_JOINT_OUTPUTS = ("lever", "deviation", "scaled", "cost", "rawCost", "matchStart", "matchEnd", "alarm")


@dataclass
class Program:
    """What the robot does, sample by sample: joint references and event signals (robot inputs)."""
    t: np.ndarray                        # (N,) s, end of each communication step
    q: np.ndarray                        # (N, n) references
    qd: np.ndarray
    qdd: np.ndarray
    events: dict = field(default_factory=dict)   # robot input name -> (N,) array
    phases: list = field(default_factory=list)   # (start s, end s, label) for reports

    def __post_init__(self):
        for name, values in self.events.items():
            if name not in ROBOT_EVENTS:
                raise ValueError(f"Program.events: {name!r} is not a RobotDynamics input ({', '.join(ROBOT_EVENTS)})")
            if len(values) != len(self.t):
                raise ValueError(f"Program.events[{name!r}]: {len(values)} samples, the program has {len(self.t)}")

    def without(self, *names) -> "Program":
        """The same motion without the given events (e.g. the nominal twin: no payload, no contact)."""
        return Program(self.t, self.q, self.qd, self.qdd,
                       {k: v for k, v in self.events.items() if k not in names}, self.phases)


def cosimulate(robot_fmu, detector_fmu, program: Program, robot_parameters: dict, detector_parameters: dict,
               teach=None, nominal: str = "model", step_sizes=None, seed: int | None = None, progress=None) -> dict:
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
    robot_params.update({f"joint[{k + 1}].q0": float(program.q[0, k]) for k in range(n)})
    det_params = {"nJoints": n, **detector_parameters}
    q_names = [f"joint[{k + 1}].q" for k in range(n)]
    tau_names = [f"joint[{k + 1}].tau" for k in range(n)]
    nom_names = [f"joint[{k + 1}].tauNominal" for k in range(n)]
    cur_names = [f"joint[{k + 1}].current" for k in range(n)]
    det_names = [f"joint[{k + 1}].{o}" for o in DETECTOR_JOINT_OUTPUTS for k in range(n)] + \
        ["alarm", "ready", "referenceLength", "rejectedSamples"]
    rec = {key: np.zeros((N, n)) for key in ("q", "tau", "tauNominal", "current", "qRef")}
    rec.update({o: np.zeros((N, n)) for o in DETECTOR_JOINT_OUTPUTS})
    rec.update({k: np.zeros(N) for k in ("anyAlarm", "ready", "referenceLength", "rejectedSamples")})
    robot = Fmu(robot_fmu, start_values=robot_params, instance_name="robot")
    twin = Fmu(robot_fmu, start_values={**robot_params, "noise.torque": 0.0}, instance_name="twin") \
        if nominal == "twin" else None
    detector = Fmu(detector_fmu, start_values=det_params, instance_name="detector")
    try:
        for s in range(N):
            refs = {f"joint[{k + 1}].qRef": program.q[s, k] for k in range(n)}
            refs.update({f"joint[{k + 1}].qdRef": program.qd[s, k] for k in range(n)})
            refs.update({f"joint[{k + 1}].qddRef": program.qdd[s, k] for k in range(n)})
            robot.set({**refs, **{name: v[s].item() for name, v in program.events.items()}})
            robot.do_step(float(steps[s]))
            out = robot.get(q_names + tau_names + nom_names + cur_names)
            q = [out[x] for x in q_names]
            tau = [out[x] for x in tau_names]
            if twin is not None:
                twin.set(refs)
                twin.do_step(float(steps[s]))
                tau_nominal = list(twin.get(tau_names).values())
            else:
                tau_nominal = [out[x] for x in nom_names]
            detector.set({**dict(zip(q_names, q)), **dict(zip(tau_names, tau)),
                          **dict(zip(nom_names, tau_nominal)), "teach": bool(teach[s])})
            detector.do_step(float(steps[s]))
            d = detector.get(det_names)
            rec["q"][s], rec["tau"][s], rec["tauNominal"][s] = q, tau, tau_nominal
            rec["current"][s] = [out[x] for x in cur_names]
            rec["qRef"][s] = program.q[s]
            for o in DETECTOR_JOINT_OUTPUTS:
                rec[o][s] = [d[f"joint[{k + 1}].{o}"] for k in range(n)]
            rec["anyAlarm"][s], rec["ready"][s] = d["alarm"], d["ready"]
            rec["referenceLength"][s], rec["rejectedSamples"][s] = d["referenceLength"], d["rejectedSamples"]
            if progress is not None and (s + 1 == N or s % max(1, N // 50) == 0):
                progress(s + 1, N)
        detector.terminate()       # ends an open teach phase (and writes its reference file)
        messages = robot.messages + detector.messages + (twin.messages if twin else [])
    finally:
        robot.close()
        detector.close()
        if twin is not None:
            twin.close()
    rec["time"] = np.cumsum(steps)
    rec["messages"] = messages
    for key in ("anyAlarm", "ready"):
        rec[key] = rec[key].astype(bool)
    rec["alarm"] = rec["alarm"].astype(bool)
    return rec
