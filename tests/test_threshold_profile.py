"""Threshold profiles along the reference (thresholdProfileFile): the FMU's C parser and
harness/detect/profile.py give the same verdicts and values; the FMU alarms exactly where a cost
exceeds the profile's value at the matched section's end (checked against a recomputation from its
own outputs and against the numpy twin); state save/restore keeps the profile; calibrate writes a
profile above margin x every nominal run's cost at that bin; package carries it into the FMU."""
import json
import os
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.fmi.detector_settings import DetectorSettings
from harness.detect.profile import (ProfileFormatError, ThresholdProfile, bin_peaks, calibrate_profile, profile_limits,
                                    read_profile, write_profile)
from harness.commission.steps import from_simulation as workflow
from harness.commission.steps.export import package
from harness.commission.logs.recording import read_recording
from harness.commission.cell.scenario import parse_scenario
from harness.commission.steps.calibration import false_alarm_bound
from harness.commission.steps.pipeline import calibrate, monitor, replay, teach
from harness.commission.steps.thresholds_file import read_profile_path
from harness.detect.twin import Detector, run_detector, step_alarms
from harness.fmi.driver import Fmu, FmuError
from harness.detect.reference import write_reference
from conftest import VP6242
from test_detector_fmu import vp6242_cycle
from test_reference_format import NO_TEXT_FILE, no_text_file
from test_workflow import SMALL

HERE = Path(__file__).parent
SRC = HERE.parent / "fmu_src"
H = b"from_index,threshold_J1,threshold_J2"

FILES = {
    "two joints": H + b"\n0,1,2\n5,1.5,0\n",
    "with the force channel": H + b",threshold_F\n0,1,2,3\n7,4,5,6\n",
    "crlf, comments, blanks, spaces": b"# profile\r\n\r\n  " + H + b" \r\n 0 ,\t1 , 2\r\n# between\n3,4,5",
    "number forms": H + b"\n0.0,+1,.5\n1e1,5.,1E-3\n-0,2,3\n",
    "nul byte": H + b"\n0,1,2\n\0",
    "stray cr": H + b"\n0,1\r,2\n",
    "header of other joints": b"from_index,threshold_J1,threshold_J2,threshold_J3\n0,1,2,3\n",
    "header missing": b"0,1,2\n",
    "header in capitals": b"FROM_INDEX,THRESHOLD_J1,THRESHOLD_J2\n0,1,2\n",
    "short row": H + b"\n0,1\n",
    "long row": H + b"\n0,1,2,3\n",
    "not a number": H + b"\n0,1,x\n",
    "decimal comma": H + b"\n0,1,5,2\n",
    "hex float": H + b"\n0,0x1p3,2\n",
    "inf": H + b"\n0,inf,2\n",
    "nan": H + b"\n0,1,NaN\n",
    "overflow": H + b"\n0,1e999,2\n",
    "negative threshold": H + b"\n0,1,-2\n",
    "negative index": H + b"\n-1,1,2\n",
    "fractional index": H + b"\n0,1,2\n2.5,1,2\n",
    "index beyond the limit": H + b"\n0,1,2\n1000001,1,2\n",
    "first row not at 0": H + b"\n3,1,2\n",
    "index not increasing": H + b"\n0,1,2\n4,1,2\n4,1,2\n",
    "index decreasing": H + b"\n0,1,2\n4,1,2\n2,1,2\n",
    "header only": H + b"\n",
    "empty": b"",
    "only comments": b"# nothing\n",
}


@pytest.fixture(scope="module")
def c_parser(tmp_path_factory):
    exe = tmp_path_factory.mktemp("profile") / "profile_dump"
    sources = [SRC / "kamdtw" / "threshold_profile.c", *sorted((SRC / "common").glob("*.c"))]
    subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-O1", "-Wall", "-Werror", "-I", str(SRC),
                    str(HERE / "native" / "profile_dump.c"), *map(str, sources), "-o", str(exe), "-lm"], check=True)
    return exe


def read_with_c(exe, path: Path):
    out = subprocess.run([str(exe), str(path), "2"], capture_output=True, timeout=60, check=True).stdout
    first, *rows = out.decode("latin-1").rstrip("\n").split("\n")
    if first.startswith("error "):
        return first[len("error "):]
    values = []
    for row in rows:
        start, *bits = row.split()
        values.append([float(start)] + [struct.unpack("<d", bytes.fromhex(h)[::-1])[0] for h in bits])
    assert int(first.split()[1]) == len(values)
    return values


def read_with_python(path: Path):
    try:
        p = read_profile(path, 2)
    except ProfileFormatError as exc:
        return str(exc)
    extra = [p.force] if p.force is not None else []
    return np.column_stack([p.starts, p.joints, *extra]).tolist()


@pytest.mark.parametrize("name", list(FILES))
def test_both_parsers_agree(name, c_parser, tmp_path):
    path = tmp_path / "profile.csv"
    path.write_bytes(FILES[name])
    c, py = read_with_c(c_parser, path), read_with_python(path)
    if isinstance(py, str):
        assert c == py
        assert f"threshold profile file '{path}'" in py
    else:
        assert isinstance(c, list) and [[struct.pack("<d", x) for x in r] for r in c] == \
            [[struct.pack("<d", float(x)) for x in r] for r in py]


@pytest.mark.parametrize("kind", NO_TEXT_FILE)
def test_both_parsers_refuse_what_is_no_regular_file_unread(kind, c_parser, tmp_path):
    from bounded import GIB, run_bounded
    from harness.detect.profile import MAX_FILE_BYTES
    path = no_text_file(kind, tmp_path, MAX_FILE_BYTES)
    done = run_bounded("import sys\nfrom harness.detect.profile import read_profile\ntry:\n"
                       "    read_profile(sys.argv[1], 2)\nexcept ValueError as exc:\n    print(exc)\n",
                       str(path), memory=GIB, timeout=60)
    assert done.stdout.strip() == read_with_c(c_parser, path), done.stderr
    assert done.stdout.startswith(f"cannot read threshold profile file '{path}': it is ")


def test_malformed_files_name_the_line_and_field(tmp_path):
    path = tmp_path / "p.csv"
    path.write_bytes(FILES["negative threshold"])
    with pytest.raises(ProfileFormatError, match=r"line 2, column 3 \(threshold_J2\): -2 is negative"):
        read_profile(path, 2)
    path.write_bytes(FILES["index not increasing"])
    with pytest.raises(ProfileFormatError, match=r"line 4, column 1 \(from_index\): 4 does not follow 4"):
        read_profile(path, 2)


def test_written_profiles_read_back_exactly(tmp_path):
    rng = np.random.default_rng(3)
    p = ThresholdProfile(np.array([0, 10, 25]), rng.uniform(0, 5, (3, 6)), rng.uniform(0, 50, 3))
    back = read_profile(write_profile(tmp_path / "p.csv", p), 6)
    assert np.array_equal(back.starts, p.starts) and np.array_equal(back.joints, p.joints)
    assert np.array_equal(back.force, p.force)


# ------------------------------------------------------------------ the FMU applies it

WINDOW = 20


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """A taught VP-6242 reference, a monitored cycle of other samples, and a profile whose bins
    cut through the range of costs seen, so that alarms come and go along the reference."""
    tmp = tmp_path_factory.mktemp("cell")
    q, dev = vp6242_cycle(n=180, seed=1)
    write_reference(tmp / "reference.csv", q, dev)
    q2, dev2 = vp6242_cycle(n=160, seed=2)
    dev2 = dev2 * 1.3 + 0.05
    return {"dir": tmp, "reference": tmp / "reference.csv", "ref": (q, dev), "q": q2, "dev": dev2}


def detector_params(cell, **extra):
    return {**VP6242.detector_parameters(), "force.x": 0.0, "force.y": 0.0, "force.z": -1.0, "window": WINDOW,
            "referenceFile": str(cell["reference"]), **extra}


def test_fmu_alarms_exactly_where_cost_exceeds_the_profile_at_match_end(detector_fmu, cell):
    params = detector_params(cell)
    plain = run_detector(detector_fmu, cell["q"], cell["dev"], parameters=params)
    ready = plain["ready"].astype(bool)
    cost = plain.joints("joint[k].cost")[ready]
    # per joint, bins whose thresholds lie between the costs seen: some samples alarm, some do not
    starts = np.array([0, 30, 60, 90, 120, 150])
    joints = np.array([np.quantile(cost, f, axis=0) for f in (0.2, 0.8, 0.5, 0.3, 0.9, 0.6)])
    joints[2, 3] = 0.0                       # a zero bin: joint 4 off where it holds
    profile = ThresholdProfile(starts, joints, None)
    write_profile(cell["dir"] / "profile.csv", profile)
    constant = np.full(6, 1e-9)              # > 0: every joint on
    out = run_detector(detector_fmu, cell["q"], cell["dev"], outputs=("cost", "matchEnd", "alarm"),
                       parameters={**params, **{f"joint[{k + 1}].threshold": float(constant[k]) for k in range(6)},
                                   "thresholdProfileFile": str(cell["dir"] / "profile.csv")})
    assert np.array_equal(out.joints("joint[k].cost"), plain.joints("joint[k].cost"))          # the profile changes no cost
    limits = profile_limits(profile, out.joints("joint[k].matchEnd"))
    expected = out["ready"].astype(bool)[:, None] & (limits > 0) & (out.joints("joint[k].cost") > limits)
    assert np.array_equal(out.joints("joint[k].alarm").astype(bool), expected)
    assert expected.any() and (~expected[ready]).any()
    assert np.array_equal(out["alarm"].astype(bool), expected.any(axis=1))
    # a joint whose constant threshold is 0 stays off, whatever the profile says
    off = run_detector(detector_fmu, cell["q"], cell["dev"], outputs=("alarm",),
                       parameters={**params, **{f"joint[{k + 1}].threshold": float(k != 1) for k in range(6)},
                                   "thresholdProfileFile": str(cell["dir"] / "profile.csv")})
    assert not off.joints("joint[k].alarm")[:, 1].any() and expected[:, 1].any()


def test_twin_gives_the_fmu_alarms_step_by_step(detector_fmu, cell):
    q, dev = cell["ref"]
    params = detector_params(cell, **{"lever.mode": 2, "lever.min": 0.02})
    plain = run_detector(detector_fmu, cell["q"], cell["dev"], parameters=params)
    ready = plain["ready"].astype(bool)
    quantile = np.quantile(plain.joints("joint[k].cost")[ready], 0.6, axis=0)
    force_q = np.quantile(plain["force.cost"][ready], [0.3, 0.7])
    profile = ThresholdProfile(np.array([0, 60, 110]), np.array([quantile * 0.7, quantile * 1.2, quantile]),
                               np.array([force_q[0], force_q[1], force_q[0]]))
    path = write_profile(cell["dir"] / "profile-force.csv", profile)
    thresholds = np.ones(6)
    fmu = run_detector(detector_fmu, cell["q"], cell["dev"], outputs=("cost", "matchEnd", "alarm"),
                       parameters={**params, "thresholdProfileFile": str(path), "force.threshold": 1.0,
                                   **{f"joint[{k + 1}].threshold": 1.0 for k in range(6)}})
    twin = Detector(DetectorSettings.for_chain(VP6242, force_x=0.0, force_y=0.0, force_z=-1.0, force_frame="base",
                                               window=WINDOW, lever_mode="residual", lever_min=0.02))
    twin.set_reference(q, dev)
    read_back = read_profile(path, 6)
    for s in range(len(cell["q"])):
        step = twin.step(cell["q"][s], cell["dev"][s])
        alarm, force_alarm = step_alarms(step, thresholds, 1.0, read_back)
        if step.ready:
            assert np.array_equal(step.match_end, fmu.joints("joint[k].matchEnd")[s])
        assert np.array_equal(alarm, fmu.joints("joint[k].alarm")[s].astype(bool)), s
        assert force_alarm == bool(fmu["force.alarm"][s]), s
    assert fmu["force.alarm"].any() and not fmu["force.alarm"].all()


def test_without_a_profile_the_constant_thresholds_hold_bit_identically(detector_fmu, cell):
    thresholds = {f"joint[{k + 1}].threshold": 0.5 for k in range(6)}
    a = run_detector(detector_fmu, cell["q"], cell["dev"], outputs=("cost", "alarm"),
                     parameters={**detector_params(cell), **thresholds})
    b = run_detector(detector_fmu, cell["q"], cell["dev"], outputs=("cost", "alarm"),
                     parameters={**detector_params(cell), **thresholds, "thresholdProfileFile": ""})
    for name in ("joint[k].alarm", "joint[k].cost"):
        assert np.array_equal(a.joints(name), b.joints(name))
    assert np.array_equal(a.joints("joint[k].alarm").astype(bool),
                          a["ready"].astype(bool)[:, None] & (a.joints("joint[k].cost") > 0.5))


def test_a_bad_profile_is_an_error_naming_file_line_and_field(detector_fmu, cell, tmp_path):
    path = tmp_path / "bad.csv"
    path.write_bytes(FILES["fractional index"].replace(H, H + b",threshold_J3,threshold_J4,threshold_J5,threshold_J6")
                     .replace(b"0,1,2\n", b"0,1,2,0,0,0,0\n").replace(b"2.5,1,2\n", b"2.5,1,2,0,0,0,0\n"))
    with pytest.raises(FmuError, match=r"bad.csv' line 3, column 1 \(from_index\): '2.5' is not a whole"):
        Fmu(detector_fmu, start_values=detector_params(cell, thresholdProfileFile=str(path))).close()
    with pytest.raises(FmuError, match=r"cannot open threshold profile file .*missing.csv"):
        Fmu(detector_fmu, start_values=detector_params(cell, thresholdProfileFile=str(tmp_path / "missing.csv"))).close()
    with pytest.raises(FmuError, match=r"is a directory, not a regular file"):
        Fmu(detector_fmu, start_values=detector_params(cell, thresholdProfileFile=str(tmp_path))).close()


def test_state_restore_keeps_the_profile(detector_fmu, cell):
    ready_cost = run_detector(detector_fmu, cell["q"], cell["dev"], parameters=detector_params(cell)).joints("joint[k].cost")
    profile = ThresholdProfile(np.array([0, 80]), np.array([np.median(ready_cost, axis=0), np.zeros(6)]), None)
    path = write_profile(cell["dir"] / "profile-state.csv", profile)
    params = detector_params(cell, thresholdProfileFile=str(path), **{f"joint[{k + 1}].threshold": 1.0 for k in range(6)})
    names = [f"joint[{k}].{o}" for o in ("alarm", "cost", "matchEnd") for k in range(1, 7)]

    def steps(fmu, first, last):
        rows = []
        for s in range(first, last):
            fmu.set({**{f"joint[{k + 1}].q": cell["q"][s, k] for k in range(6)},
                     **{f"joint[{k + 1}].tau": cell["dev"][s, k] for k in range(6)}})
            fmu.do_step(0.008)
            rows.append(fmu.get(names))
        return rows

    with Fmu(detector_fmu, start_values=params) as fmu:
        steps(fmu, 0, 60)
        blob = fmu.slave.serializeFMUstate(state := fmu.slave.getFMUstate())
        first = steps(fmu, 60, 160)
        fmu.slave.setFMUstate(state)
        fmu.slave.freeFMUstate(state)
        assert steps(fmu, 60, 160) == first
    assert any(row[f"joint[{k}].alarm"] for row in first for k in range(1, 7))
    with Fmu(detector_fmu, start_values=params) as other:
        state = other.slave.deSerializeFMUstate(blob)
        other.slave.setFMUstate(state)
        other.slave.freeFMUstate(state)
        assert steps(other, 60, 160) == first


# ------------------------------------------------------------------ calibration rule

def test_calibrated_profile_is_above_margin_times_every_peak_in_reach():
    rng = np.random.default_rng(0)
    length, runs = 97, 5
    peaks = []
    for _ in range(runs):
        end = np.column_stack([rng.integers(0, length, 300), rng.integers(0, length, 300)])
        peaks.append(bin_peaks(rng.uniform(0, 3, (300, 2)), end, np.ones(300, bool), length))
    limits = calibrate_profile(peaks, margin=2.0, bin_width=10, spread=7, floor=0.25)
    assert limits.shape == (10, 2)
    top = np.max(peaks, axis=0)
    for b in range(10):
        reach = top[max(b * 10 - 7, 0):min(b * 10 + 10 + 7, length)]
        assert np.all(limits[b] >= 2.0 * reach.max(axis=0))
        assert np.allclose(limits[b], np.maximum(2.0 * reach.max(axis=0), 0.25 * 2.0 * top.max(axis=0)))


# ------------------------------------------------------------------ calibrate, monitor, package

PROFILED = SMALL.replace("[calibrate]\nruns = 3", "[calibrate]\nruns = 3\nprofile = true")


@pytest.fixture(scope="module")
def profiled_cell(tmp_path_factory):
    """Taught and calibrated with profile = true; the calibration runs' recordings kept."""
    out = tmp_path_factory.mktemp("profiled")
    scenario = parse_scenario(PROFILED, "profiled.toml")
    assert scenario.profile
    reference = teach(scenario, out)
    seen = []
    real_run_cell = workflow.run_cell

    def recording_run_cell(*args, **kwargs):
        seen.append(rec := real_run_cell(*args, **kwargs))
        return rec
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(workflow, "run_cell", recording_run_cell)
        result = calibrate(scenario, reference, out)
    return scenario, reference, result, out, seen


def test_calibrate_writes_a_profile_above_margin_times_every_nominal_cost_at_its_bin(profiled_cell):
    scenario, reference, result, out, seen = profiled_cell
    written = json.loads((out / "thresholds.json").read_text())
    assert written["profile"] == "threshold-profile.csv"           # relative to the thresholds file's folder
    assert result.profile == str((out / "threshold-profile.csv").resolve())
    assert read_profile_path(out / "thresholds.json") == Path(result.profile)
    profile = read_profile(result.profile, 6)
    assert profile.force is not None                  # lever_mode residual: the force channel's column too
    monitored = np.array(result.monitored)
    on = np.r_[monitored, True]
    assert len(seen) == scenario.calibrate_runs
    for rec in seen:               # every ready sample's cost is within the profile at its matched end / margin
        ready = rec["ready"].astype(bool)
        limits = profile_limits(profile, rec.joints("joint[k].matchEnd")[ready].astype(int),
                                rec["force.matchEnd"][ready].astype(int))
        costs = np.column_stack([rec.joints("joint[k].cost")[ready], rec["force.cost"][ready]])
        assert np.all(limits[:, on] >= scenario.margin * costs[:, on] - 1e-12)
    # the profile is tighter than the constant thresholds somewhere, and never above them
    constant = np.r_[result.thresholds, result.force_threshold]
    table = np.column_stack([profile.joints, profile.force])
    assert np.all(table[:, on] <= constant[on] + 1e-12) and np.any(table[:, on] < 0.9 * constant[on])
    # the leave-one-out estimate is the profile's, with its bound
    far = result.false_alarm_rate
    assert far.cycles_upper_95 == false_alarm_bound(round(far.cycles * result.runs), result.runs)


def test_monitor_applies_the_profile_and_the_packaged_fmu_alarms_identically(profiled_cell, tmp_path):
    scenario, reference, result, out, _ = profiled_cell
    run = monitor(scenario, reference, result, tmp_path / "run")
    rec = run.recording
    profile = read_profile(result.profile, 6)
    ready = rec["ready"].astype(bool)
    limits = profile_limits(profile, rec.joints("joint[k].matchEnd").astype(int))
    on = np.array(result.thresholds) > 0
    expected = ready[:, None] & on & (rec.joints("joint[k].cost") > limits)
    np.testing.assert_array_equal(rec.joints("joint[k].alarm"), expected)
    np.testing.assert_array_equal(rec.joints("harness.joint[k].thresholdNow")[:, on], limits[:, on])     # what the report draws
    assert (tmp_path / "run" / "cost.png").is_file()
    assert rec.joints("joint[k].alarm").any()                              # the 60 N collision
    fmu = package(scenario, reference, result, tmp_path / "Packaged.fmu")
    names = zipfile.ZipFile(fmu).namelist()
    assert "resources/threshold-profile.csv" in names and "resources/reference.csv" in names
    assert zipfile.ZipFile(fmu).read("resources/threshold-profile.csv") == Path(result.profile).read_bytes()
    saved = read_recording(tmp_path / "run" / "recording.csv")
    # the robot's qd, qdd as monitor fed them (force_mode payload, velocity.source 1)
    motion = {key: np.column_stack([saved.extra[f"joint[{k + 1}].{key}"] for k in range(6)]) for key in ("qd", "qdd")}
    alone = run_detector(fmu, saved.q, tau=saved.tau, tau_nominal=saved.tau_nominal, **motion)
    np.testing.assert_array_equal(alone.joints("joint[k].cost"), rec.joints("joint[k].cost"))
    np.testing.assert_array_equal(alone.joints("joint[k].alarm").astype(bool), rec.joints("joint[k].alarm"))
    np.testing.assert_array_equal(alone["force.alarm"].astype(bool), rec["force.alarm"].astype(bool))
    replayed = replay(tmp_path / "run" / "recording.csv", scenario, reference, result, tmp_path / "replay")
    np.testing.assert_array_equal(replayed.recording.joints("joint[k].alarm"), rec.joints("joint[k].alarm"))
    np.testing.assert_array_equal(replayed.recording.joints("harness.joint[k].thresholdNow"),
                                  rec.joints("harness.joint[k].thresholdNow"))
    # the same FMU with the profile switched off is today's constant rule
    flat = run_detector(fmu, saved.q, tau=saved.tau, tau_nominal=saved.tau_nominal, parameters={"thresholdProfileFile": ""},
                        **motion)
    np.testing.assert_array_equal(flat.joints("joint[k].alarm").astype(bool),
                                  ready[:, None] & on & (rec.joints("joint[k].cost") > np.array(result.thresholds)))


def test_thresholds_naming_a_missing_profile_is_an_error(tmp_path):
    path = tmp_path / "thresholds.json"
    path.write_text(json.dumps({"thresholds": [1.0] * 6, "profile": "gone.csv"}))
    with pytest.raises(ValueError, match="profile '.*gone.csv' does not exist"):
        read_profile_path(path)
    path.write_text(json.dumps({"thresholds": [1.0] * 6}))
    assert read_profile_path(path) is None


def test_a_copied_cell_folder_runs_with_its_own_profile_and_survives_the_original_moving(profiled_cell, tmp_path,
                                                                                          capsys):
    """thresholds.json names its profile relative to itself: kamdtw package of a backup copy carries
    the copy's profile (here a tenth of the original's), and still does once the original is gone."""
    from harness import cli
    scenario, reference, result, out, _ = profiled_cell
    original = tmp_path / "cell"
    shutil.copytree(out, original)
    backup = tmp_path / "backup"
    shutil.copytree(original, backup)
    profile = read_profile(backup / "threshold-profile.csv", 6)
    write_profile(backup / "threshold-profile.csv",
                  ThresholdProfile(profile.starts, profile.joints / 10, profile.force / 10))
    cell_file = tmp_path / "profiled.toml"
    cell_file.write_text(PROFILED)

    def package_backup(name: str) -> bytes:
        fmu = tmp_path / name
        code = cli.main(["-q", "package", str(cell_file), "--reference", str(backup / "reference.csv"),
                         "--thresholds", str(backup / "thresholds.json"), "--out", str(fmu)])
        assert code == 0, capsys.readouterr().err
        return zipfile.ZipFile(fmu).read("resources/threshold-profile.csv")

    assert package_backup("Backup.fmu") == (backup / "threshold-profile.csv").read_bytes()
    original.rename(tmp_path / "moved")
    assert package_backup("Moved.fmu") == (backup / "threshold-profile.csv").read_bytes()


def test_an_absolute_profile_path_of_an_older_calibrate_is_the_file_of_that_name_beside_it(tmp_path):
    """Older calibrates stored the profile's absolute path, always beside thresholds.json: a copy of
    such a folder takes its own profile; where there is none beside it, the path as written."""
    elsewhere = tmp_path / "original"
    elsewhere.mkdir()
    (elsewhere / "threshold-profile.csv").write_text("from_index,threshold_J1\n0,27.3\n")
    copy = tmp_path / "copy"
    copy.mkdir()
    path = copy / "thresholds.json"
    path.write_text(json.dumps({"thresholds": [1.0], "profile": str(elsewhere / "threshold-profile.csv")}))
    assert read_profile_path(path) == (elsewhere / "threshold-profile.csv").resolve()
    (copy / "threshold-profile.csv").write_text("from_index,threshold_J1\n0,2.73\n")
    assert read_profile_path(path) == (copy / "threshold-profile.csv").resolve()
