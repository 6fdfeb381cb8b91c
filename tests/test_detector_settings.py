"""DetectorSettings, generated from the detector's variable table: its defaults are the FMU's own
start values, its words the table's choices (the C header's enums too), its codecs round-trip,
bad values are refused naming the parameter, and each derived rule says what the FMU does."""
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from conftest import VP6242
from harness.detect.twin import run_detector
from harness.fmi.detector_settings import LEVER_MODES, METHODS, PARAMETERS, DetectorSettings
from test_detector_fmu import vp6242_cycle

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "modelDescription"))
import generate  # noqa: E402


def test_the_defaults_are_the_fmus_start_values(detector_fmu):
    starts = {v.name: v.start for v in read_model_description(str(detector_fmu)).modelVariables
              if v.causality == "parameter"}
    params = DetectorSettings(n_joints=7).to_params()
    assert set(params) == set(starts)                       # every parameter, nothing else
    for name, value in params.items():
        start = starts[name]
        expected = {"true": True, "false": False}.get(start, start) if isinstance(value, bool) else \
            (start or "") if isinstance(value, str) else type(value)(start)
        assert value == expected or name == "nJoints", name      # seven joints asked for, to see joint[7]'s


def test_the_words_are_the_tables_choices_and_the_c_headers_enums(tmp_path):
    with open(ROOT / "modelDescription" / "KaMdtwDetector.toml", "rb") as fh:
        table = {e["name"]: e for e in tomllib.load(fh)["variable"]}
    assert generate.main([str(ROOT / "modelDescription" / "KaMdtwDetector.toml"), "--header", str(tmp_path / "h.h")]) == 0
    header = (tmp_path / "h.h").read_text()
    enumerated = [p for p in PARAMETERS if p.choices is not None]
    assert {p.name for p in enumerated} == {"dh.convention", "force.frame", "method", "lever.mode", "matcher",
                                            "force.mode", "velocity.source", "force.channel", "deviation.filter"}
    for p in enumerated:
        assert list(p.choices) == table[p.name]["choices"] and (p.min, p.max) == (0, len(p.choices) - 1)
        for value, word in enumerate(p.choices):
            assert f"    {generate.choice_constant('KAMDTWDETECTOR', p.name, word)} = {value}," in header
            assert p.number(word) == value and p.word(value) == word


@pytest.mark.parametrize("change,message", [
    ({"min": 0}, "takes no 'min'"),
    ({"start": 3}, "'start' = 3 is not one of the choices' values 0..2"),
    ({"choices": ["clamp", "clamp", "residual"]}, "names a word twice"),
    ({"choices": ["Clamp", "residual"], "start": 0}, "'Clamp' is not a lower-case word"),
    ({"type": "Real", "unit": ""}, "only an Integer takes 'choices'"),
])
def test_the_table_refuses_malformed_choices(change, message):
    entry = {"name": "lever.mode", "vr": 21, "type": "Integer", "causality": "parameter", "variability": "fixed",
             "start": 0, "choices": ["clamp", "regularized", "residual"], **change}
    table = {"model": {"name": "M"}, "variable": [entry]}
    with pytest.raises(generate.TableError, match=message):
        generate.expand(table)


def test_from_params_and_to_params_round_trip():
    settings = DetectorSettings.for_chain(VP6242, lever_mode="residual", force_mode="payload", window=40,
                                          joint_threshold=(1.0, 2.0, 0.0, 0.5, 0.0, 3.0))
    params = settings.to_params()
    assert params["lever.mode"] == 2 and params["force.mode"] == 1 and params["joint[2].threshold"] == 2.0
    assert DetectorSettings.from_params(params) == settings
    assert DetectorSettings.from_params({**params, "lever.mode": "residual"}) == settings     # a word does too
    assert settings.with_params({"lever.mode": 0}).lever_mode == "clamp"
    assert "joint[7].a" not in params and DetectorSettings.from_params({"nJoints": 7}).joint_a[6] == 0.0
    changed = settings.to_params(only_changed=True)
    assert changed["lever.mode"] == 2 and "matcher" not in changed and changed["nJoints"] == 6
    assert DetectorSettings.from_params(changed) == settings


@pytest.mark.parametrize("build,message", [
    (lambda: DetectorSettings(lever_mode="loose"), "lever_mode = 'loose': one of 'clamp', 'regularized', 'residual'"),
    (lambda: DetectorSettings.from_params({"lever.mode": 3}), r"lever.mode = 3: one of 0 'clamp'"),
    (lambda: DetectorSettings(window=1), r"window = 1: must be within \[2, 100000\]"),
    (lambda: DetectorSettings(lever_min=float("nan")), "lever_min = nan: must be finite"),
    (lambda: DetectorSettings(n_joints=7, joint_a=(0.0,) * 6), "joint_a: 7 values are needed"),
    (lambda: DetectorSettings(force_mode="payload", force_frame="tool"), "needs force_frame = 'base'"),
    (lambda: DetectorSettings(force_z=0.0), "must not be zero"),
    (lambda: DetectorSettings.from_params({"lever.nonsense": 1}), "no parameter 'lever.nonsense'"),
    (lambda: DetectorSettings.from_params({"joint[8].a": 1.0}), r"no parameter 'joint\[8\].a'"),
])
def test_bad_settings_are_refused_naming_the_parameter(build, message):
    with pytest.raises((ValueError, KeyError), match=message):
        build()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("lever_mode", LEVER_MODES)
def test_the_derived_rules_say_what_the_fmu_does(detector_fmu, tmp_path, method, lever_mode):
    from harness.detect.reference import write_reference
    q_ref, dev_ref = vp6242_cycle(n=80, seed=1)
    q, dev = vp6242_cycle(n=40, seed=2)
    settings = DetectorSettings.for_chain(VP6242, method=method, lever_mode=lever_mode, window=10, lever_min=0.02,
                                          reference_file=str(write_reference(tmp_path / "r.csv", q_ref, dev_ref)))
    out = run_detector(detector_fmu, q, dev, parameters=settings.to_params(), outputs=("lever", "scaled"))
    ready = out["ready"].astype(bool)
    # the task force's channel: matched (a section found) exactly where the settings say it is
    assert ready.any() and bool((out["force.matchEnd"][ready] >= 0).all()) == settings.has_force_channel
    # dividing by the levers: the base joint, which no vertical force turns (lever 0), is then
    # matched as something else than its deviation
    assert np.abs(out.joints("joint[k].lever")[:, 0]).max() < 1e-12
    assert (not np.allclose(out.joints("joint[k].scaled")[:, 0], dev[:, 0], rtol=1e-12)) == settings.is_lever_scaled


def test_the_payload_levers_take_the_robots_motion_where_the_settings_say(detector_fmu):
    from test_force_mode import payload_cycle
    q, qd, qdd, dev = payload_cycle(n=30, seed=3)
    for source in ("estimate", "inputs"):
        settings = DetectorSettings.for_chain(VP6242, force_mode="payload", velocity_source=source)
        levers = [run_detector(detector_fmu, q, dev, parameters=settings.to_params(), qd=qd * scale, qdd=qdd * scale,
                               outputs=("lever",)).joints("joint[k].lever") for scale in (1.0, 3.0)]
        assert (not np.allclose(*levers)) == settings.takes_motion_inputs
