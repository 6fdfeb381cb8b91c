"""What DetectorSettings (harness/fmi/detector_settings.py, generated from the detector's variable
table) does with its fields: checks them, translates them from and to the FMU's start values (words
of enumerated parameters <-> their numbers, per-joint tuples <-> ``joint[k].*``), and the rules
derived from them, each in this one place: whether the detector has the task force's channel,
whether it divides by the levers, whether the levers are a payload's, whether it takes the robot's
qd and qdd, its force direction, tool point and DH chain."""
from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from ..model.dh import DhChain

if TYPE_CHECKING:
    from typing import Self

_PER_JOINT = re.compile(r"^joint\[(\d+)\]\.(.+)$")


@dataclass(frozen=True)
class Parameter:
    """One parameter of the detector's table, as the settings know it."""
    name: str                       # the FMU's, e.g. "lever.mode", "joint[k].a"
    field: str                      # the settings' field, e.g. "lever_mode", "joint_a"
    type: str                       # Real, Integer, Boolean, String
    per_joint: bool
    choices: tuple[str, ...] | None  # an enumerated Integer's words, value = index
    min: float | None = None
    max: float | None = None
    start: Any = None               # the table's start value (per joint: one for each of maxJoints)

    def number(self, word: str) -> int:
        """An enumerated parameter's value for its word; ValueError naming the choices."""
        if self.choices is None or word not in self.choices:
            raise ValueError(f"{self.name} = {word!r}: {self._expected()}")
        return self.choices.index(word)

    def word(self, value: int) -> str:
        """An enumerated parameter's word for its value; ValueError naming the choices."""
        if self.choices is None or isinstance(value, bool) or not isinstance(value, int) \
                or not 0 <= value < len(self.choices):
            raise ValueError(f"{self.name} = {value!r}: {self._expected()}")
        return self.choices[value]

    def _expected(self) -> str:
        return "one of " + ", ".join(f"{i} {w!r}" for i, w in enumerate(self.choices or ()))

    def checked(self, value: Any, label: str) -> Any:
        """value as this parameter's field holds one element of it (a word, a float, an int, a bool,
        a str); ValueError naming label where it is not one, or outside the range."""
        if self.choices is not None:
            if not isinstance(value, str) or value not in self.choices:
                raise ValueError(f"{label} = {value!r}: one of {', '.join(map(repr, self.choices))}")
            return value
        if self.type == "String":
            if not isinstance(value, str):
                raise ValueError(f"{label} = {value!r}: must be a string")
            return value
        if self.type == "Boolean":
            if not isinstance(value, bool):
                raise ValueError(f"{label} = {value!r}: must be true or false")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                (self.type == "Integer" and not float(value).is_integer()):
            raise ValueError(f"{label} = {value!r}: must be {'an integer' if self.type == 'Integer' else 'a number'}")
        value = int(value) if self.type == "Integer" else float(value)
        if not math.isfinite(value):
            raise ValueError(f"{label} = {value!r}: must be finite")
        if (self.min is not None and value < self.min) or (self.max is not None and value > self.max):
            raise ValueError(f"{label} = {value!r}: must be within [{self.min if self.min is not None else ''}, "
                             f"{self.max if self.max is not None else ''}]")
        return value


class DetectorRules:
    """The behaviour of DetectorSettings: its checks, codecs and derived rules (see the module)."""
    PARAMETERS: ClassVar[tuple[Parameter, ...]] = ()

    # ------------------------------------------------------------ checks
    def __post_init__(self) -> None:
        n = self.n_joints
        for p in self.PARAMETERS:
            value = getattr(self, p.field)
            if p.per_joint:
                if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) < n:
                    raise ValueError(f"{p.field}: {n} values are needed (one per joint), got {value!r}")
                value = tuple(p.checked(v.item() if hasattr(v, "item") else v, f"{p.name.replace('[k]', f'[{k + 1}]')}")
                              for k, v in enumerate(list(value)[:n]))
            else:
                value = p.checked(value.item() if hasattr(value, "item") else value, p.field)
            object.__setattr__(self, p.field, value)
        if not any(self.force):
            raise ValueError("force.x/y/z = (0, 0, 0): the contact-force direction must not be zero")
        if self.force_mode in ("payload", "wrench") and self.force_frame != "base":
            raise ValueError(f"force_mode = {self.force_mode!r} needs force_frame = 'base' (force is then where gravity "
                             f"points), not {self.force_frame!r}")

    # ------------------------------------------------------------ codecs
    @classmethod
    def parameter(cls, name: str) -> Parameter:
        """The parameter of an FMU name ("lever.mode", "joint[k].a" or "joint[3].a"); KeyError if none."""
        found = _PER_JOINT.match(name)
        key = f"joint[k].{found.group(2)}" if found else name
        for p in cls.PARAMETERS:
            if p.name == key:
                return p
        raise KeyError(f"the detector has no parameter {name!r}")

    @classmethod
    def from_params(cls, params: Mapping[str, Any], base: Self | None = None) -> Self:
        """Settings from FMU start values ({"lever.mode": 2, "joint[1].a": 0.1, ...}: enumerated
        parameters as numbers or words), the others those of base (default: the table's)."""
        base = cls() if base is None else base
        values = {p.field: getattr(base, p.field) for p in cls.PARAMETERS}
        for p in cls.PARAMETERS:        # per joint: base's, then the table's for joints base lacks
            if p.per_joint:
                values[p.field] = [*values[p.field], *p.start[len(values[p.field]):]]
        for name, value in params.items():
            p = cls.parameter(name)
            value = value.item() if hasattr(value, "item") else value
            if p.choices is not None and not isinstance(value, str):
                value = p.word(int(value) if isinstance(value, float) and value.is_integer() else value)
            if p.per_joint:
                joint = _PER_JOINT.match(name)
                k = int(joint.group(1)) if joint else 0
                if not 1 <= k <= len(values[p.field]):
                    raise KeyError(f"the detector has no parameter {name!r} (joints 1..{len(values[p.field])})")
                values[p.field] = [*values[p.field][:k - 1], value, *values[p.field][k:]]
            else:
                values[p.field] = value
        return cls(**values)

    def to_params(self, only_changed: bool = False) -> dict[str, Any]:
        """Every parameter as the FMU takes it: {FMU name: number, bool or str}, enumerated ones as
        their numbers, per-joint ones for joints 1..n_joints. only_changed: only those that differ
        from the table's start values, which the FMU has of its own (nJoints always), e.g. for a
        parameter set of an SSP."""
        out: dict[str, Any] = {}
        for p in self.PARAMETERS:
            value = getattr(self, p.field)
            if p.per_joint:
                for k, v in enumerate(value):
                    if not only_changed or v != p.start[k]:
                        out[p.name.replace("[k]", f"[{k + 1}]")] = p.number(v) if p.choices else v
            elif not only_changed or value != p.start or p.name == "nJoints":
                out[p.name] = p.number(value) if p.choices else value
        return out

    def with_params(self, params: Mapping[str, Any]) -> Self:
        """These settings with some FMU start values changed (from_params with these as base)."""
        return type(self).from_params(params, self)

    def replace(self, **changes: Any) -> Self:
        """These settings with some fields changed (and checked)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]  # a dataclass: DetectorSettings

    @classmethod
    def for_chain(cls, chain: DhChain, **fields: Any) -> Self:
        """Settings for an arm: its DH table and tool point, and fields as given (the rest the table's)."""
        kinematic = {"n_joints": chain.n_joints, "dh_convention": cls.parameter("dh.convention").word(int(chain.convention)),
                     "joint_a": tuple(chain.a), "joint_alpha": tuple(chain.alpha), "joint_d": tuple(chain.d),
                     "joint_offset": tuple(chain.offset), "joint_type": tuple(int(t) for t in chain.joint_type),
                     **dict(zip(("tool_x", "tool_y", "tool_z", "tool_roll", "tool_pitch", "tool_yaw"), chain.tool))}
        return cls(**{**kinematic, **fields})

    # ------------------------------------------------------------ derived rules
    @property
    def force(self) -> tuple[float, float, float]:
        """The contact-force direction as given (force.x/y/z; the detector normalizes it)."""
        return (self.force_x, self.force_y, self.force_z)

    @property
    def tool(self) -> tuple[float, float, float, float, float, float]:
        """The tool point: (x, y, z, roll, pitch, yaw) in the last DH frame."""
        return (self.tool_x, self.tool_y, self.tool_z, self.tool_roll, self.tool_pitch, self.tool_yaw)

    def chain(self) -> DhChain:
        """The arm's DH chain as the detector sees it, its tool point included."""
        return DhChain(a=self.joint_a, alpha=self.joint_alpha, d=self.joint_d, offset=self.joint_offset,
                       joint_type=self.joint_type, convention=self.parameter("dh.convention").number(self.dh_convention),
                       tool=self.tool)

    @property
    def frame(self) -> int:
        """force.frame as the lever functions take it: 0 base, 1 tool."""
        return self.parameter("force.frame").number(self.force_frame)

    @property
    def has_force_channel(self) -> bool:
        """Whether the detector matches the task force as a channel of its own (KA-mDTW, residual)."""
        return self.method == "ka-mdtw" and self.lever_mode == "residual"

    @property
    def is_lever_scaled(self) -> bool:
        """Whether what the detector matches is the deviation divided by the lever (KA-mDTW in a
        mode other than the residual): then a joint whose levers are all but zero cannot see the
        task's force. mDTW and the residual match torques in the deviations' unit."""
        return self.method == "ka-mdtw" and self.lever_mode != "residual"

    @property
    def uses_payload_levers(self) -> bool:
        """Whether the levers are a carried payload's, from q, qd and qdd (force.mode payload, or
        wrench: its whole wrench)."""
        return self.force_mode in ("payload", "wrench")

    @property
    def payload_shape(self) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        """force.mode wrench's payload per unit mass: its centre of mass (tool frame, m) and its inertia
        divided by its mass (m^2: xx, xy, xz, yy, yz, zz), as the FMU takes them."""
        com = (self.payload_com_x, self.payload_com_y, self.payload_com_z)
        inertia = (self.payload_inertia_xx, self.payload_inertia_xy, self.payload_inertia_xz, self.payload_inertia_yy,
                   self.payload_inertia_yz, self.payload_inertia_zz)
        return com, tuple(v / self.payload_mass for v in inertia)

    @property
    def takes_motion_inputs(self) -> bool:
        """Whether the detector takes the robot's qd and qdd as inputs (payload levers, velocity.source inputs)."""
        return self.uses_payload_levers and self.velocity_source == "inputs"
