"""Whether a cell's logs have a usable nominal, and the matcher that works on them where they do not.

The detector matches the deviation measured - nominal. KA-mDTW divides it by lever lengths and
takes out the task force that best explains all joints (lever_mode "residual"): with a nominal
that explains the arm's own dynamics, what is left is the task's force and anomalies. Where the
nominal explains little of the signal (nominal = "zero", or a model the logs contradict), the
deviation is the arm's gravity and inertia torques, which no single task force explains; the
residual then holds them, and its thresholds grow past what a collision adds. mDTW matches the
deviation unscaled, whatever it holds (docs/user-guide.md, "Is the nominal usable?", measured).

The rule (nominal_verdict, the one place it is decided): the deviation's rms over the signal's,
pooled over the joints and the logs (measured and deviation in the log's unit), at most
USABLE_RATIO. For nominal = "identified" the deviation is the fit's cross-validated residual at
teach, and the calibration logs' own (which it was not fitted on) at calibrate.
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from ...fmi.text import open_regular
from .recording import MAX_BYTES, MAX_LINE_BYTES, RecordingError

# deviation rms / signal rms at most this: the nominal explains at least 1 - 0.4² = 84 % of the
# signal's power. Measured on co-simulated load-manipulation logs (docs/user-guide.md): the
# controller's model leaves 0.16 on a UR10e and 0.36 on a VP-6242 (its 2 kg payload's torques are
# in the deviation, as they should be), a model 40 % light 0.47 on the UR10e (KA-mDTW then
# false-alarmed on 4 of 8 nominal cycles, mDTW on none), zero 1 (3 of 8 against none)
USABLE_RATIO = 0.4
WITHOUT_NOMINAL = "mdtw"       # the matcher for logs without a usable nominal
COMMENT = "nominal:"           # the reference's comment line that states the verdict at teach


@dataclass(frozen=True)
class NominalVerdict:
    """The rule's figure and verdict: where the nominal comes from, the deviation's rms over the
    signal's, whether that is usable, and on what it was measured."""
    source: str                 # columns, model, identified, zero
    ratio: float
    usable: bool
    basis: str                  # "the teach logs", "the calibration logs", "cross-validated"

    def text(self) -> str:
        """One line for people: the figure, the limit and the verdict."""
        verdict = "usable" if self.usable else f"not usable: the default matcher is {WITHOUT_NOMINAL}"
        return (f"{self.source}, deviation rms / signal rms {self.ratio:.3f} on {self.basis} (usable up to "
                f"{USABLE_RATIO:g}): {verdict}")

    def to_json(self) -> dict:
        """The verdict as thresholds.json states it."""
        return asdict(self)


def nominal_verdict(deviation_power: ArrayLike, signal_power: ArrayLike, source: str, basis: str) -> NominalVerdict:
    """The rule: sums of squares per joint of the deviation and of the measured signal (any number of
    logs added up), pooled over the joints; usable where the ratio of their roots is at most
    USABLE_RATIO (a nominal of zero is never usable: its deviation is the signal)."""
    deviation, signal = float(np.sum(deviation_power)), float(np.sum(signal_power))
    ratio = float(np.sqrt(deviation / signal)) if signal > 0 else 1.0
    return NominalVerdict(source, ratio, source != "zero" and ratio <= USABLE_RATIO, basis)


def default_method(verdict: NominalVerdict | None, detector: dict) -> tuple[str | None, str | None]:
    """The matcher the verdict sets, where the cell file's [detector] names none (None: the cell's own),
    and a warning where the file's explicit method is known to fail on such logs (None: no warning)."""
    if verdict is None or verdict.usable:
        return None, None
    given = detector.get("method")
    if given is None:
        return WITHOUT_NOMINAL, None
    if given != WITHOUT_NOMINAL:
        return None, (f"the nominal is not usable ({verdict.text()}); [detector] method = \"{given}\" divides the "
                      "deviation by levers that the arm's own unmodelled torques do not follow: on such logs it missed "
                      f"most collisions that method = \"{WITHOUT_NOMINAL}\" found (docs/user-guide.md)")
    return None, None


def comment_line(verdict: NominalVerdict) -> str:
    """The reference's comment line stating the verdict at teach."""
    return f"{COMMENT} {verdict.text()}"


def stated_verdict(reference: os.PathLike | str) -> str | None:
    """The verdict a reference's header comment states (teach from logs writes it), as written; None where
    it states none (a simulated cell's reference)."""
    try:
        with open_regular(reference, f"reference file '{reference}'", RecordingError, MAX_BYTES) as fh:
            while (line := fh.readline(MAX_LINE_BYTES).decode("utf-8", errors="replace")).lstrip().startswith("#"):
                body = line.lstrip()[1:].strip()
                if body.startswith(COMMENT):
                    return body[len(COMMENT):].strip()
    except (RecordingError, OSError):
        pass
    return None
