"""The KaMdtwDetector FMU through fmpy: compliance, teach/monitor, reference files, the numpy twin
as a second implementation, the paper's qualitative result, and clear errors on bad input."""
import math
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from harness.fmi.detector_settings import DetectorSettings
from harness.model import dh
from harness.fmi.build import build_fmu
from harness.detect.twin import Detector, run_detector
from harness.fmi.driver import Fmu, FmuError
from harness.detect.matching import mdtw_matrix
from harness.detect.reference import read_reference, write_reference
from conftest import VP6242, rebuild_with_fmpy

# A planar two-link arm (1 m links) in a vertical plane, gravity along -y: joint 1's lever is the
# horizontal reach, 1 + cos(q2) with q1 = 0, so a wanted lever L is q2 = acos(L - 1).
PLANAR = dh.DhChain(a=(1.0, 1.0), alpha=(0, 0), d=(0, 0), offset=(0, 0), name="planar")
PLANAR_PARAMS = {**PLANAR.detector_parameters(), "force.x": 0.0, "force.y": -1.0, "force.z": 0.0}


def planar_samples(lever1, force, rng, noise=0.005):
    """q and torque deviations J^T F of a force F(t) along -y for joint-1 levers lever1(t)."""
    q = np.column_stack([np.zeros_like(lever1), np.arccos(np.asarray(lever1) - 1.0)])
    dev = np.empty_like(q)
    for s, qs in enumerate(q):
        dirs, points, T = dh.joint_axes(PLANAR, qs)
        r = T[:3, 3] - points
        dev[s] = force[s] * np.einsum("ij,ij->i", dirs, np.cross(r, [0.0, -1.0, 0.0]))
    return q, dev + noise * rng.normal(size=dev.shape)


def vp6242_cycle(n=240, seed=0):
    """A smooth VP-6242 motion and deviations of a 2 kg load picked at a third and released at
    two thirds of it (torque deviations J^T m g)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)
    q = np.column_stack([0.8 * np.sin(2 * math.pi * t), 0.3 + 0.4 * np.sin(math.pi * t), 0.5 - 0.6 * t,
                         0.2 * np.cos(3 * t), -0.9 + 0.5 * t, 0.1 * t])
    mass = np.where((t > 1 / 3) & (t < 2 / 3), 2.0, 0.0)
    dev = np.empty_like(q)
    for s in range(n):
        dirs, points, T = dh.joint_axes(VP6242, q[s])
        dev[s] = mass[s] * 9.81 * np.einsum("ij,ij->i", dirs, np.cross(T[:3, 3] - points, [0, 0, -1.0]))
    return q, dev + 0.02 * rng.normal(size=dev.shape)


def test_fmpy_validate_is_clean(detector_fmu):
    assert validate_fmu(str(detector_fmu)) == []


def test_fmu_layout_and_default_simulation(detector_fmu):
    names = zipfile.ZipFile(detector_fmu).namelist()
    assert "binaries/linux64/KaMdtwDetector.so" in names
    assert "sources/kamdtw_detector_fmu.c" in names and "sources/KaMdtwDetector_variables.h" in names
    result = simulate_fmu(str(detector_fmu), stop_time=0.4, output_interval=0.008)
    assert len(result) == 51 and not result["ready"].any()


def test_teach_then_monitor_finds_the_taught_section(detector_fmu):
    q, dev = vp6242_cycle()
    m = 40
    # teach the whole cycle, then replay a stretch of it: the window must be found where it was taught
    qs = np.vstack([q, q[100:100 + m]])
    ds = np.vstack([dev, dev[100:100 + m]])
    teach = np.r_[np.ones(len(q), bool), np.zeros(m, bool)]
    out = run_detector(detector_fmu, qs, ds, teach=teach, parameters={"window": m})
    assert out["referenceLength"][-1] == len(q)
    assert not out["ready"][:-1].any() and out["ready"][-1]
    assert out["windowFill"][len(q)] == 1                 # the window restarted empty after teach
    for k in range(1, 6):                                 # joint 1 carries no weight
        assert out.joints("joint[k].cost")[-1, k] == 0.0
        assert (out.joints("joint[k].matchStart")[-1, k], out.joints("joint[k].matchEnd")[-1, k]) == (100, 100 + m - 1)


def test_fmu_equals_numpy_twin_step_by_step(detector_fmu, tmp_path):
    q, dev = vp6242_cycle(seed=1)
    ref_path = write_reference(tmp_path / "ref.csv", q, dev)
    q2, dev2 = vp6242_cycle(n=200, seed=2)
    params = {"window": 30, "referenceFile": str(ref_path), "lever.min": 0.01}
    out = run_detector(detector_fmu, q2, dev2, parameters=params)
    twin = Detector(DetectorSettings.for_chain(VP6242, window=30, lever_min=0.01))
    twin.set_reference(*read_reference(ref_path))
    near_ties = 0
    for s in range(len(q2)):
        r = twin.step(q2[s], dev2[s])
        np.testing.assert_allclose(out.joints("joint[k].lever")[s, :6], r.lever, atol=1e-12)
        np.testing.assert_allclose(out.joints("joint[k].scaled")[s, :6], r.scaled, rtol=1e-12, atol=1e-12)
        assert bool(out["ready"][s]) == r.ready
        np.testing.assert_allclose(out.joints("joint[k].cost")[s, :6], r.cost, rtol=1e-9, atol=1e-12)
        for k in range(6):
            matched = (out[f"joint[{k + 1}].matchStart"][s], out[f"joint[{k + 1}].matchEnd"][s])
            if matched == (r.match_start[k], r.match_end[k]):
                assert out.joints("joint[k].rawCost")[s, k] == pytest.approx(r.raw_cost[k], rel=1e-9, abs=1e-12)
                continue
            # The two implementations' lever lengths differ in the last bits, so where two paths
            # cost the same to ~1e-12 they may pick different ones: the FMU's must then be as cheap.
            near_ties += 1
            window = np.array(twin._scaled)[:, k]
            last_row = mdtw_matrix(window, twin.reference_scaled[:, k])[-1]
            assert last_row[out.joints("joint[k].matchEnd")[s, k]] == pytest.approx(r.cost[k], rel=1e-9)
    assert near_ties <= 0.02 * len(q2) * 6


def test_reference_output_file_round_trips_and_resources_folder(detector_fmu, tmp_path):
    q, dev = vp6242_cycle(seed=3)
    written = tmp_path / "taught.csv"
    m = 25
    monitor = slice(60, 60 + m)
    qs, ds = np.vstack([q, q[monitor]]), np.vstack([dev, dev[monitor]])
    teach = np.r_[np.ones(len(q), bool), np.zeros(m, bool)]
    taught = run_detector(detector_fmu, qs, ds, teach=teach,
                          parameters={"window": m, "referenceOutputFile": str(written)})
    q_ref, dev_ref = read_reference(written)
    np.testing.assert_array_equal(q_ref, q)           # %.17g: exact round trip
    np.testing.assert_array_equal(dev_ref, dev)
    # the same file bundled in the FMU's resources folder, named relative to it
    bundled = build_fmu("KaMdtwDetector", tmp_path, filename="Bundled.fmu", resources={"cell.csv": written})
    loaded = run_detector(bundled, q[monitor], dev[monitor], parameters={"window": m, "referenceFile": "cell.csv"})
    assert loaded["referenceLength"][-1] == len(q)
    np.testing.assert_array_equal(loaded.joints("joint[k].cost")[-1], taught.joints("joint[k].cost")[-1])
    np.testing.assert_array_equal(loaded.joints("joint[k].matchStart")[-1], taught.joints("joint[k].matchStart")[-1])


def test_teach_append_composes_a_reference(detector_fmu):
    q, dev = vp6242_cycle(n=60)
    teach = np.r_[np.ones(30, bool), np.zeros(5, bool), np.ones(25, bool)]
    out = run_detector(detector_fmu, q, dev, teach=teach, parameters={"window": 10, "teachAppend": True})
    assert out["referenceLength"][-1] == 55
    out = run_detector(detector_fmu, q, dev, teach=teach, parameters={"window": 10})
    assert out["referenceLength"][-1] == 25


def test_thresholds_raise_alarms(detector_fmu):
    q, dev = vp6242_cycle(seed=4)
    m = 30
    bumped = dev[100:100 + m].copy()
    bumped[15:25, 2] += 8.0                              # a collision torque on joint 3
    qs, ds = np.vstack([q, q[100:100 + m], q[100:100 + m]]), np.vstack([dev, dev[100:100 + m], bumped])
    teach = np.r_[np.ones(len(q), bool), np.zeros(2 * m, bool)]
    params = {"window": m, **{f"joint[{k}].threshold": 5.0 for k in range(1, 7)}}
    out = run_detector(detector_fmu, qs, ds, teach=teach, parameters=params)
    nominal_end, bumped_end = len(q) + m - 1, len(q) + 2 * m - 1
    assert not out["alarm"][nominal_end] and out.joints("joint[k].cost")[nominal_end].max() == 0.0
    assert out["alarm"][bumped_end] and out.joints("joint[k].alarm")[bumped_end, 2]
    assert not out.joints("joint[k].alarm")[bumped_end, [0, 1, 3, 4, 5]].any()


def test_ka_mdtw_finds_the_right_phase_where_mdtw_does_not(detector_fmu):
    """Section 4 of the paper in miniature: the reference has a carry phase at small levers and a
    short insertion spike; the window is a carry at a much longer lever. Unscaled, its deviations
    look like the spike's flanks (mDTW matches there); scaled, like the carry (KA-mDTW)."""
    rng = np.random.default_rng(0)
    lever = np.r_[np.full(20, 0.5), np.linspace(0.5, 0.7, 100), np.full(30, 0.7), np.full(20, 0.7)]
    force = np.r_[np.zeros(20), np.ones(100), np.ones(10), np.interp(np.arange(10), [0, 4.5, 9], [1, 4, 1]),
                  np.ones(10), np.zeros(20)]
    q_ref, dev_ref = planar_samples(lever, force, rng)
    carry = set(range(20, 130)) | set(range(140, 150))
    spike = set(range(130, 140))
    q_win, dev_win = planar_samples(np.linspace(1.9, 1.7, 40), np.ones(40), rng)
    qs, ds = np.vstack([q_ref, q_win]), np.vstack([dev_ref, dev_win])
    teach = np.r_[np.ones(len(q_ref), bool), np.zeros(40, bool)]
    results = {}
    for method in (0, 1):
        out = run_detector(detector_fmu, qs, ds, teach=teach,
                           parameters={**PLANAR_PARAMS, "window": 40, "method": method})
        start, end = out.joints("joint[k].matchStart")[-1, 0], out.joints("joint[k].matchEnd")[-1, 0]
        results[method] = (set(range(start, end + 1)), out.joints("joint[k].cost")[-1, 0], out.joints("joint[k].rawCost")[-1, 0])
    ka_section, ka_cost, ka_raw = results[0]
    md_section, md_cost, _ = results[1]
    assert ka_section <= carry
    assert md_section & spike and not md_section <= carry
    assert ka_raw > 10 * ka_cost          # the section's unscaled (realistic) error is far larger


# ------------------------------------------------------------------ bad input, clear messages

def _init_error(fmu_path, params):
    with pytest.raises(FmuError) as info:
        Fmu(fmu_path, start_values=params)
    return str(info.value)


@pytest.mark.parametrize("params,message", [
    ({"force.x": 0.0, "force.y": 0.0, "force.z": 0.0}, "force.x/y/z = (0, 0, 0)"),
    ({"nJoints": 9}, "nJoints = 9"),
    ({"dh.convention": 2}, "dh.convention = 2"),
    ({"joint[3].type": 4}, "joint[3].type = 4"),
    ({"window": 1}, "window = 1"),
    ({"referenceFile": "/no/such/file.csv"}, "cannot open reference file '/no/such/file.csv'"),
])
def test_bad_parameters_are_reported(detector_fmu, params, message):
    assert message in _init_error(detector_fmu, params)


@pytest.mark.parametrize("content,message", [
    ("", "is empty"),
    ("q1,q2,q3,q4,q5,q6,deviation1\n", "header has 7 columns, expected 12"),
    ("q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,torque6\n",
     "column 12: header expected 'deviation6', found 'torque6'"),
    ("# c\nq1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6\n"
     "1,2,3,4,5,6,7,8,9,10,11,12\n1,2,3,4,x5,6,7,8,9,10,11,12\n", "line 4, column 5 (q5): 'x5' is not a number"),
    ("q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6\n"
     "1,2,3,4,5,6,7,8,9,10,11,12\n1,2,3\n", "line 3: 3 values, expected 12"),
    ("q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6\n"
     "1,2,3,4,5,6,7,8,9,10,11,nan\n", "column 12 (deviation6): 'nan' is not finite"),
])
def test_bad_reference_files_name_line_and_column(detector_fmu, tmp_path, content, message):
    path = tmp_path / "ref.csv"
    path.write_text(content)
    assert message in _init_error(detector_fmu, {"referenceFile": str(path)})


def test_reference_shorter_than_window_is_an_error(detector_fmu, tmp_path):
    q, dev = vp6242_cycle(n=20)
    path = write_reference(tmp_path / "short.csv", q, dev)
    assert "has 20 samples" in _init_error(detector_fmu, {"referenceFile": str(path), "window": 50})


def test_non_finite_input_is_rejected_and_window_kept(detector_fmu):
    q, dev = vp6242_cycle(n=80)
    with Fmu(detector_fmu, start_values={"window": 20}) as fmu:
        for s in range(60):
            fmu.set({**{f"joint[{k + 1}].q": q[s, k] for k in range(6)},
                     **{f"joint[{k + 1}].tau": dev[s, k] for k in range(6)}, "teach": s < 50})
            fmu.do_step(0.008)
        before = fmu.get(["windowFill", "joint[2].cost", "referenceLength"])
        fmu.set({"joint[2].tau": float("nan")})
        fmu.do_step(0.008)
        assert any("joint[2].tau is not finite; sample rejected" in w for w in fmu.warnings())
        after = fmu.get(["windowFill", "joint[2].cost", "referenceLength", "rejectedSamples"])
        assert after["rejectedSamples"] == 1
        assert {k: after[k] for k in before} == before
        fmu.set({"joint[2].tau": 0.0})
        fmu.do_step(0.008)                                  # and it goes on
        assert fmu.get(["windowFill"])["windowFill"] == before["windowFill"] + 1


def test_wrong_state_and_unknown_references_are_errors(detector_fmu):
    with Fmu(detector_fmu) as fmu:
        with pytest.raises(FmuError, match="cannot set window: it is a fixed parameter and the FMU is initialized"):
            fmu.set({"window": 10})
        fmu.set({"joint[1].threshold": 2.0})               # tunable: allowed
        with pytest.raises(FmuError, match="cannot set joint\\[1\\].cost"):
            fmu.set({"joint[1].cost": 1.0})
        with pytest.raises(FMICallException):
            fmu.slave.getReal([99999])
        assert any("unknown value reference 99999" in m.message for m in fmu.messages)


def test_sources_rebuild_with_fmpy_compile(detector_fmu, tmp_path):
    rebuilt = rebuild_with_fmpy(detector_fmu, tmp_path)
    q, dev = vp6242_cycle(n=70)
    teach = np.r_[np.ones(50, bool), np.zeros(20, bool)]
    a = run_detector(rebuilt, q, dev, teach=teach, parameters={"window": 10})
    b = run_detector(detector_fmu, q, dev, teach=teach, parameters={"window": 10})
    np.testing.assert_array_equal(a.joints("joint[k].cost"), b.joints("joint[k].cost"))


def test_reference_longer_than_the_limit_is_an_error(tmp_path):
    # the FMU reads with the documented limit of 1,000,000 samples; the same parser with a small one
    from harness.detect import native_detector as _core
    q, dev = vp6242_cycle(n=30)
    path = write_reference(tmp_path / "long.csv", q, dev)
    assert _core.reference_check(path, 6, 30) == 30
    with pytest.raises(ValueError, match=r"line 32: more than 29 samples \(the limit\)"):
        _core.reference_check(path, 6, 29)


def test_teaching_beyond_the_capacity_warns_once_and_keeps_the_first_samples(detector_fmu):
    q, dev = vp6242_cycle(n=40)
    out = run_detector(detector_fmu, q, dev, teach=np.arange(40) < 25, parameters={"window": 5, "referenceCapacity": 10})
    assert out["referenceLength"][-1] == 10
    full = [m.message for m in out.messages if "the reference is full" in m.message]
    assert len(full) == 1 and "referenceCapacity = 10" in full[0]
