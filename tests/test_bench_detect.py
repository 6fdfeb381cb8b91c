"""`kamdtw bench-detect`: cycles generated from a spec and its seed, detectors replayed on the same
samples and calibrated by one rule on cycles that are never scored, results that do not depend on
the Dask cluster, and the paper's claims on simulated VP-6242 cells (numbers recorded, orderings
asserted)."""
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from harness.benchmarks.detection import execute, metrics
from harness.benchmarks.detection.cycles import generate, plan
from harness.benchmarks.detection.detectors import DETECTORS, momentum_observer
from harness.benchmarks.detection.run import run_benchmark
from harness.benchmarks.detection.spec import SpecError, load_spec, parse_spec
from harness.detect.levers import lever_lengths
from harness.model.robots import VP6242_DH
from harness.sim.cosim import cosimulate, robot_inputs
from harness.sim.programs import Program
from harness.tasks.drilling import DRILL_RAMP, drilling
from harness.sim.trajectory import point_to_point

# Short cycles, one target per task, a handful of runs: enough for orderings, quick to run.
TINY = """
name = "tiny"
seed = 11
robots = ["vp6242"]
tasks = ["load-manipulation", "snap-fit"]
[cycle]
move_time = 0.3
dwell = 0.1
[variation]
pose = [0.0, 0.15]
timing = [0.0, 0.15]
[runs]
calibrate = 2
nominal = 2
collision = 6
missing-part = 1
wrong-payload = 1
misalignment = 1
[collision]
bins = [5.0, 25.0, 100.0]
[poses.vp6242.load-manipulation]
pick = [0.0, 0.9, 0.6, 0.0, 0.9, 0.0]
targets = [[0.9, 0.7, 0.9, 0.0, 0.8, 0.0]]
[poses.vp6242.snap-fit]
pick = [0.0, 0.8, 0.7, 0.0, 0.9, 0.0]
targets = [[0.6, 0.7, 0.9, 0.0, 0.8, 0.0]]
"""


@pytest.fixture(scope="module")
def tiny():
    return parse_spec(TINY, "tiny.toml")


@pytest.fixture(scope="module")
def clusters():
    """A 2-worker and a 1-worker cluster (processes, one thread each), reached by their scheduler
    addresses as an existing cluster would be."""
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as two, \
            LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as one:
        yield {2: two.scheduler_address, 1: one.scheduler_address}


# the benchmark run on the clusters: one task of the tiny spec
SMALL = TINY.replace('tasks = ["load-manipulation", "snap-fit"]', 'tasks = ["snap-fit"]')


@pytest.fixture(scope="module")
def two_workers(clusters):
    return run_benchmark(parse_spec(SMALL, "small.toml"), scheduler=clusters[2], progress=False)


def test_built_in_specs_load_and_bad_specs_are_named():
    default, full = load_spec(), load_spec(full=True)
    assert default.name == "default" and full.name == "full"
    assert len(plan(full)) > 5 * len(plan(default))
    for text, message in (("robots = ['kr6']", "line 1: robots: unknown robot 'kr6'"),
                          ("colour = 1", "line 1: colour: unknown field"),
                          ("[runs]\ncollisions = 3", "line 2: [runs].collisions: unknown field"),
                          ("robots = ['ur10']", "bad.toml: [poses.ur10].load-manipulation: is missing"),
                          ("[variation]\npose = [-0.1]", "line 2: [variation].pose: entry 1: -0.1 is out of range"),
                          ("[collision]\nbins = [10.0, 5.0]", "must increase")):
        with pytest.raises(SpecError, match=message.replace("[", r"\[").replace("]", r"\]")):
            parse_spec(text, "bad.toml")
    with pytest.raises(SpecError, match="no such file or built-in benchmark spec"):
        load_spec("nonexistent")


def test_a_failing_run_is_raised_in_the_client_without_the_workers_traceback(capfd):
    """A task's exception comes back to the client (the command's one error line); the worker does
    not log it with its traceback on stderr as well."""
    from harness.benchmarks.detection.run import _client
    with _client(1, None) as client:
        with pytest.raises(ValueError, match="invalid literal for int"):
            client.gather([client.submit(int, "x", pure=False)])
    assert "Compute Failed" not in capfd.readouterr().err


# Every field of a spec is checked when it is read, before any work goes to the cluster: a string
# where a number belongs, a link the arms do not have, a typo, a number out of its range or against
# another field; each names the file, the line and the field.
BAD_SPECS = [
    ('[detectors]\nwindow = "40"', "line 2: [detectors].window: must be an integer, got '40'"),
    ('[cycle]\nmove_time = "0.6"', "line 2: [cycle].move_time: must be a number, got '0.6'"),
    ('[collision]\nduration = "0.15"', "line 2: [collision].duration: must be a number, got '0.15'"),
    ("[collision]\nlinks = [100]", "line 2: [collision].links: link 100 is not a link of vp6242 (links 1..6)"),
    ('[collision]\nlinks = [2, "3"]', "line 2: [collision].links: entry 2: must be an integer, got '3'"),
    ("[collision]\nlinks = [0]", "line 2: [collision].links: entry 1: 0 is out of range"),
    ("[poses.vp6242.snap-fit]\npick = [0.0, 0.8, 0.7, 0.0, 0.9, 0.0]\ntargets = [[0.6, 0.7, 0.9, 0.0, 0.8, 0.0]]\n"
     "tragets = 1", "line 4: [poses.vp6242.snap-fit].tragets: unknown field (known: pick, targets)"),
    ('[poses.vp6242.snap-fit]\npick = [0.0, 0.8, 0.7, 0.0, 0.9, 0.0]\ntargets = [[0.6, 0.7, "x", 0.0, 0.8, 0.0]]',
     "line 3: [poses.vp6242.snap-fit].targets: target 1, joint 3: must be a number, got 'x'"),
    ("[poses.ur10.snap-fit]\npick = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\ntargets = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]",
     "line 1: [poses].ur10: poses of 'ur10', which the spec does not run"),
    ("[poses.vp6242.welding]\npick = [0.0]", "line 1: [poses.vp6242].welding: 'welding' is not a task"),
    ("[poses]\nvp6242 = 3", "line 2: [poses].vp6242: must be a table, got 3"),
    ("name = 3", "line 1: name: must be a string"),
    ('robots = ["ur5", "ur5"]', "line 1: robots: 'ur5' is given 2 times"),
    ('[detectors]\nonly = "ka-mdtw"', "line 2: [detectors].only: must be a list of names"),
    ("[detectors]\nprofile_bin = 0", "line 2: [detectors].profile_bin: 0 is out of range"),
    ("[detectors]\nlowpass_hz = 100.0", "line 2: [detectors].lowpass_hz: 100 Hz is not below the Nyquist frequency"),
    ("[detectors]\nobserver_gain = 200.0", "line 2: [detectors].observer_gain: 200 1/s times the 0.008 s step is 1.6"),
    ("[variation]\nnoise = [0.1, 0.01]", "line 2: [variation].noise: [0.1, 0.01]: [low, high] of a uniform draw"),
    ("[variation]\njitter = 0.01", "line 2: [variation].jitter: 0.01 s is more than half the 0.008 s step"),
    ("[variation]\npause_probability = 3.0", "line 2: [variation].pause_probability: 3.0 is out of range [0.0, 1.0]"),
    ("[cycle]\nmove_time = 0.0", "line 2: [cycle].move_time: 0.0 is out of range [0.05, 600.0]"),
    ("[cycle]\ndrill_time = 0.05", "line 2: [cycle].drill_time: 0.05 s: a drilling must outlast"),
    ("[collision]\nduration = 0.001", "line 2: [collision].duration: 0.001 s is shorter than one step"),
    ("[runs]\ncollision = 1e3", "line 2: [runs].collision: must be an integer, got 1000.0"),
    ("step = 0", "line 1: step: 0 is out of range"),
    # the [artefacts] table (harness.sim.artefacts.read_table)
    ("artefacts = 3", "line 1: artefacts: must be a table, got 3"),
    ("[artefacts]\nglitchs = 1", "line 2: [artefacts].glitchs: unknown field (known: drift, drift_hours, drop,"),
    ("[artefacts]\nglitches = 1", "line 1: [artefacts].glitch_size: is 0 with glitches = 1"),
    ("[artefacts]\nglitches = 1.5", "line 2: [artefacts].glitches: must be an integer, got 1.5"),
    ("[artefacts]\nglitch_size = -1.0", "line 2: [artefacts].glitch_size: -1.0 is out of range [0.0, 100.0]"),
    ('[artefacts]\nglitch_at = "middle"', "line 2: [artefacts].glitch_at: 'middle' is not one of ends, rest, any"),
    ("[artefacts]\nglitch_joints = [7]", "line 2: [artefacts].glitch_joints: joint 7 is not a joint of vp6242 "
     "(joints 1..6)"),
    ("[artefacts]\nglitch_joints = [0]", "line 2: [artefacts].glitch_joints: entry 1: 0 is out of range"),
    ("[artefacts]\njitter = 0.005", "line 2: [artefacts].jitter: 0.005 s is more than half the 0.008 s step"),
    ("[artefacts]\ndrop = 0.9", "line 2: [artefacts].drop: 0.9 is out of range [0.0, 0.5]"),
    ('[artefacts]\nrate = "0.9"', "line 2: [artefacts].rate: must be a number, got '0.9'"),
    ("[artefacts]\nrate = 0.0", "line 2: [artefacts].rate: 0.0 is out of range [0.1, 10.0]"),
    ("[artefacts]\nstop_transient = 0.1\ntransient_time = 0.001",
     "line 3: [artefacts].transient_time: 0.001 s is shorter than one step (0.008 s)"),
]


@pytest.mark.parametrize("text, message", BAD_SPECS)
def test_a_spec_is_checked_field_by_field_when_it_is_read(text, message):
    with pytest.raises(SpecError) as error:
        parse_spec(text, "bad.toml")
    assert str(error.value).startswith("bad.toml") and message in str(error.value)


def test_a_glitch_in_a_nominal_cycle_is_scored_as_the_glitch_and_the_clean_cycle_beside_it(tiny):
    """One nominal cycle, scored without and with one glitch of J2's nominal torque: the clean
    cycle does not alarm, the glitched one alarms at the glitch's sample on J2 (the threshold
    detector: that sample alone), and the alarms are put down to the glitch."""
    from harness.benchmarks.detection.run import thresholds_of
    text = TINY.replace("[collision]", "[artefacts]\nglitches = 1\nglitch_size = 0.5\nglitch_joints = [2]\n"
                        "[detectors]\nonly = ['threshold', 'ka-mdtw', 'ka-mdtw-residual-median']\njoints = 'all'\n[collision]")
    spec = parse_spec(text.replace('tasks = ["load-manipulation", "snap-fit"]', 'tasks = ["snap-fit"]'), "glitch.toml")
    runs = plan(spec)
    reference = execute.reference_run(spec, next(r for r in runs if r.role == "reference"))
    calibration = [execute.calibration_run(spec, r, reference) for r in runs if r.role == "calibrate"]
    thresholds = thresholds_of(spec, calibration, reference)
    nominal = next(r for r in runs if r.role == "nominal")
    result = execute.scored_run(spec, nominal, reference, thresholds)
    (glitch,) = result["artefacts"]["injected"]
    assert glitch.kind == "glitch" and glitch.joints == (1,)
    clean, glitched = result["detectors"]["threshold"], result["artefacts"]["detectors"]["threshold"]
    assert not clean["alarm_cycle"] and clean["alarm_samples"] == 0
    assert glitched["alarm_samples"] == 1 and glitched["by_artefact"] == {"glitch": {"J2": 1}}
    # a matcher's window carries the glitch: J2 alarms over the samples after it
    matcher = result["artefacts"]["detectors"]["ka-mdtw"]
    assert matcher["alarm_samples"] > result["detectors"]["ka-mdtw"]["alarm_samples"]
    assert matcher["by_artefact"]["glitch"]["J2"] > 1
    # with each deviation's median of three first, the glitch is gone
    median = "ka-mdtw-residual-median"
    assert result["artefacts"]["detectors"][median]["alarm_samples"] == result["detectors"][median]["alarm_samples"]
    # the run's rows and the summary say so, beside the clean figures
    bench = {"spec": spec, "references": {(nominal.robot, nominal.task): reference}, "scored": [result],
             "thresholds": {(nominal.robot, nominal.task): thresholds}}
    rows = {r["detector"]: r for r in metrics.run_rows(bench)}
    assert rows["threshold"]["art_alarms_by_artefact"] == "glitch: J2 1"
    assert rows["threshold"]["artefacts"] == f"glitch J2@{glitch.first}"
    text = metrics.markdown(bench)
    assert "| snap-fit | threshold | 0/1 -> 1/1 | 0 -> 1 | 0/0 -> 0/0 | - -> - | glitch: J2 1 |" in text


def test_without_artefacts_the_outputs_have_no_artefact_columns(two_workers):
    """The built-in specs other than 'artefacts' have none on (their figures are those of before the
    table existed), and a run without them writes the same columns as before."""
    for name in ("default", "full", "goals", "goals-anchor"):
        assert not load_spec(name).artefacts.active
    assert load_spec("artefacts").artefacts.active
    rows = metrics.run_rows(two_workers)
    assert "artefacts" not in two_workers["scored"][0]
    assert not [k for k in rows[0] if k.startswith("art") or k == "alarm_samples"]
    assert not [k for k in metrics.summary(two_workers)[0] if k.startswith("art") or k == "false_alarm_samples"]
    assert "Without -> with the artefacts" not in metrics.markdown(two_workers)


def test_goals_anchor_is_the_goals_load_cells_with_the_observers_of_the_payloads_model():
    from harness.benchmarks.detection.detectors import detectors_of
    from harness.benchmarks.detection.spec import OBSERVER_PAYLOADS
    goals, anchor = load_spec("goals"), load_spec("goals-anchor")
    assert anchor.tasks == ("load-manipulation",) and anchor.robots == goals.robots
    assert {"ka-mdtw-payload", "default", "observer", *OBSERVER_PAYLOADS} == set(detectors_of(anchor))
    assert set(OBSERVER_PAYLOADS) <= set(detectors_of(goals))
    for key in ("seed", "step", "cycle", "variation", "runs", "collision"):
        assert getattr(anchor, key) == getattr(goals, key), key
    for key in ("window", "margin", "observer_gain", "observer_start", "joints", "usable_lever"):
        assert anchor.detectors[key] == goals.detectors[key], key

    def first_cell(spec):       # the first cell's runs draw the same cycles: the same indices
        return [(r.index, r.role, r.ordinal) for r in plan(spec) if (r.robot, r.task) == spec.cells()[0]]
    assert goals.cells()[0] == anchor.cells()[0] and first_cell(goals) == first_cell(anchor)


def test_collisions_hit_only_the_links_the_spec_names(tiny):
    """links = [2] on a 6-joint arm: every collision on link 2 (never 'any link', as a link out of
    range once became)."""
    spec = parse_spec(TINY.replace("bins = [5.0, 25.0, 100.0]", "bins = [5.0, 25.0, 100.0]\nlinks = [2]"), "two.toml")
    robot = execute.context(spec, "vp6242", "load-manipulation").robot
    args = (6, robot.tool()[:3], [np.zeros(3)] * 6, robot.lower, robot.upper)
    runs = [r for r in plan(spec) if r.role == "collision"]
    assert {generate(spec, run, *args).location for run in runs} == {"link 2"}


def test_cli_refuses_a_bad_spec_in_one_line_before_starting_a_cluster(tmp_path, capsys):
    """Through the CLI: exit 1, one error line naming the file, line and field, no traceback and no
    'internal error' (a string where a number belongs once ended in a TypeError), and no cluster
    started (it would take seconds and print its own lines)."""
    from harness.cli import main
    for text, message in (('[detectors]\nwindow = "40"', "[detectors].window: must be an integer"),
                          ("[collision]\nlinks = [100]", "[collision].links: link 100 is not a link of vp6242"),
                          ("[detectors]\ncolour = 1", "[detectors].colour: unknown field")):
        spec = tmp_path / "bad.toml"
        spec.write_text(text)
        assert main(["-q", "bench-detect", str(spec), "--out", str(tmp_path / "out")]) == 1
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.splitlines() == [f"kamdtw bench-detect: error: {spec} line 2: {message}"
                                             + captured.err.split(message, 1)[1].rstrip("\n")]
        assert not (tmp_path / "out").exists()
    spec.write_bytes(b"\xff\xfe name")
    assert main(["bench-detect", str(spec)]) == 1
    assert capsys.readouterr().err.startswith(f"kamdtw bench-detect: error: benchmark spec '{spec}' cannot be read")


def test_a_cycle_is_its_spec_seed_and_run_index(tiny):
    robot = execute.context(tiny, "vp6242", "load-manipulation").robot
    args = (6, robot.tool()[:3], [np.zeros(3)] * 6, robot.lower, robot.upper)
    runs = [r for r in plan(tiny) if r.role == "collision"]
    a, b = generate(tiny, runs[0], *args), generate(tiny, runs[0], *args)
    assert np.array_equal(a.program.q, b.program.q) and a.force == b.force and a.anomaly == b.anomaly
    for name in a.program.events:
        assert np.array_equal(a.program.events[name], b.program.events[name])
    assert a.manipulators == b.manipulators
    other = generate(tiny, runs[1], *args)
    assert other.force != a.force
    reseeded = generate(replace(tiny, seed=12), runs[0], *args)
    assert reseeded.force != a.force
    first, last = a.anomaly       # the collision acts exactly on its labelled samples
    links = [robot_inputs(a.program, a.manipulators, s)["collision.link"] for s in range(len(a.program.t))]
    hit = np.flatnonzero(links)
    assert (hit[0], hit[-1]) == (first, last)


def test_drilling_feeds_a_constant_force_along_the_tool_z():
    pick, poses = np.zeros(6), [[0.3] * 6, [-0.3] * 6]
    program = drilling(pick, poses, feed=40.0, step=0.004, move_time=0.5, dwell=0.2, drill_time=0.6,
                       factors=[1.0, 2.0], missing=())
    force = -program.events["force.tool.z"]
    for (start, end, label), factor in zip(program.phases, (1.0, 2.0)):
        assert label.startswith("drilling")
        steady = (program.t > start + DRILL_RAMP + 1e-9) & (program.t <= end - DRILL_RAMP - 1e-9)
        assert np.allclose(force[steady], 40.0 * factor)
        assert np.all(np.abs(program.qd[(program.t > start) & (program.t <= end)]) < 1e-12)   # at rest
    outside = np.ones(len(program.t), bool)
    for start, end, _ in program.phases:
        outside &= ~((program.t > start) & (program.t <= end))
    assert np.all(force[outside] == 0)
    missing = drilling(pick, poses, 40.0, 0.004, 0.5, 0.2, 0.6, missing=(2,))
    start, end, _ = missing.phases[1]
    assert np.all(missing.events["force.tool.z"][program.t > start] == 0)
    with pytest.raises(ValueError, match="drill_time"):
        drilling(pick, poses, 40.0, drill_time=0.05)


def test_momentum_observer_gives_the_external_torque(tiny):
    # The arm holds a pose while a constant force pushes its TCP; in steady state the observer's
    # residual is J(q)^T F, the Jacobian from pinocchio (an oracle independent of the FMU).
    ctx = execute.context(tiny, "vp6242", "load-manipulation")
    q0 = np.array([0.3, 0.9, 0.6, 0.4, 0.9, 0.2])
    traj = point_to_point([q0, q0], 1.2, 0.008)
    force = np.array([20.0, -10.0, 15.0])
    on = traj.t > 0.4
    events = {f"force.base.{axis}": np.where(on, f, 0.0) for axis, f in zip("xyz", force)}
    program = Program(traj.t, traj.q, traj.qd, traj.qdd, events)
    rec = cosimulate(ctx.robot_fmu, ctx.detector_fmu, program, {**ctx.robot_parameters, "noise.torque": 0.0},
                     ctx.detector.to_params())
    q, qd, tau = (rec.joints(f"joint[k].{v}") for v in ("q", "qd", "tau"))
    r = momentum_observer(ctx.observer_model, q, qd, tau - ctx.friction(qd),
                          np.diff(np.r_[0.0, rec["time"]]), 40.0, start=25)
    model = ctx.robot.model
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q[-1], ctx.robot.tcp_frame, pin.LOCAL_WORLD_ALIGNED)
    expected = J[:3].T @ force
    assert np.allclose(r[-1], expected, atol=0.02 * np.abs(expected).max())
    assert np.abs(r[40:50]).max() < 0.05 * np.abs(expected).max()      # no force yet: no residual


def test_the_observer_with_the_payloads_model_leaves_what_its_model_gets_wrong(tiny):
    # The arm holds a pose and picks up the payload at 0.4 s: the observer without a payload model
    # sees the payload's weight as an external torque, the one with the exact model nothing, the one
    # with 10 % more mass a tenth of the weight with the opposite sign (pinocchio's gravity torques).
    ctx = execute.context(tiny, "vp6242", "load-manipulation")
    q0 = np.array([0.3, 0.9, 0.6, 0.4, 0.9, 0.2])
    traj = point_to_point([q0, q0], 1.2, 0.008)
    attached = traj.t > 0.4
    program = Program(traj.t, traj.q, traj.qd, traj.qdd, {"payload.attached": attached})
    rec = cosimulate(ctx.robot_fmu, ctx.detector_fmu, program, {**ctx.robot_parameters, "noise.torque": 0.0},
                     ctx.detector.to_params())
    q, qd, tau = (rec.joints(f"joint[k].{v}") for v in ("q", "qd", "tau"))
    dt = np.diff(np.r_[0.0, rec["time"]])

    def residual(name=None):
        return momentum_observer(ctx.observer_model, q, qd, tau - ctx.friction(qd), dt, 40.0, 25,
                                 ctx.payload_models.get(name), attached)[-1]
    exact = ctx.payload_models["observer-payload"]
    weight = pin.computeGeneralizedGravity(exact, exact.createData(), q[-1]) - \
        pin.computeGeneralizedGravity(ctx.observer_model, ctx.observer_model.createData(), q[-1])
    scale = np.abs(weight).max()
    assert np.allclose(residual(), -weight, atol=0.02 * scale)
    assert np.abs(residual("observer-payload")).max() < 0.02 * scale
    assert np.allclose(residual("observer-payload-mass"), 0.1 * weight, atol=0.02 * scale)
    off = residual("observer-payload-com")
    assert 0.02 * scale < np.abs(off).max() < 0.5 * scale        # 1 cm of a 5 cm lever: a share of the weight


def test_detectors_are_calibrated_on_cycles_they_are_never_scored_on(two_workers):
    runs = {r.index: r for r in two_workers["runs"]}
    calibrated = set(two_workers["calibrated"])
    scored = {s["run"].index for s in two_workers["scored"]}
    assert calibrated and scored and not calibrated & scored
    assert {runs[i].role for i in calibrated} == {"calibrate"}
    spec = two_workers["spec"]
    assert len(calibrated) == spec.runs["calibrate"] * len(spec.cells())
    # every detector's threshold follows from its own peak scores on those cycles, by one rule
    for cell, thresholds in two_workers["thresholds"].items():
        monitored = two_workers["references"][cell]["monitored"]
        assert monitored.any() and not monitored.all()
        for _name, values in thresholds.items():
            joints, beyond = values[:len(monitored)], values[len(monitored):]     # beyond: the task force's channel
            assert np.all(np.isinf(joints[~monitored])) and np.all(np.isfinite(joints[monitored]))
            assert np.all(np.isfinite(beyond))


def test_results_do_not_depend_on_the_number_of_workers(two_workers, clusters, tmp_path, capsys):
    # the same spec on one worker, through the command line
    from harness.cli import main
    spec = tmp_path / "small.toml"
    spec.write_text(SMALL)
    assert main(["bench-detect", str(spec), "--scheduler", clusters[1], "--out", str(tmp_path / "one")]) == 0
    assert "| snap-fit | ka-mdtw |" in capsys.readouterr().out
    written = metrics.write_outputs(two_workers, tmp_path / "two")
    for name in ("runs.csv", "summary.csv", "summary.md", "thresholds.csv"):
        assert (tmp_path / "one" / name).read_text() == (tmp_path / "two" / name).read_text(), name
    assert len(written["runs"].read_text().splitlines()) == 1 + len(DETECTORS) * (2 + 6 + 1 + 1)


def test_ka_mdtw_detects_lighter_collisions_than_the_residual_threshold(two_workers, tmp_path):
    rows = [r for r in metrics.run_rows(two_workers) if r["class"] == "collision"]
    detected = {name: sorted(r["force_N"] for r in rows if r["detector"] == name and r["detected"])
                for name in ("threshold", "ka-mdtw")}
    print("lightest detected collision, N:", {k: v[:1] for k, v in detected.items()})
    assert detected["ka-mdtw"], "KA-mDTW detected no collision"
    assert not detected["threshold"] or detected["ka-mdtw"][0] < detected["threshold"][0]
    assert len(detected["ka-mdtw"]) > len(detected["threshold"])
    written = metrics.write_outputs(two_workers, tmp_path)
    assert written["markdown"].read_text().startswith("Detection benchmark 'tiny'")
    assert "| snap-fit | ka-mdtw |" in written["text"]
    assert all(p.stat().st_size > 1000 for p in written["figures"])
    header = written["runs"].read_text().splitlines()[0]
    assert header.startswith("run,robot,task,class,detector,pose_level")


# the paper's cells' timing: phases long enough against the window to tell where a match lies
CLAIMS_CYCLE = {**load_spec().cycle, "move_time": 0.8, "dwell": 0.16}


def _aligned(spec, measurement_spec=None, count=3):
    """Per matcher and joint, the share of in-phase samples matched at the true point of the phase,
    over `count` pose-varied nominal cycles; the reference taught from spec's nominal cycle."""
    measurement_spec = measurement_spec or spec
    runs = plan(measurement_spec)
    reference = execute.reference_run(spec, next(r for r in plan(spec) if r.role == "reference"))
    nominal = [r for r in runs if r.role == "nominal" and r.task == spec.tasks[0]][:count]
    zero = {name: 0.0 for name in DETECTORS}
    out = {}
    for run in nominal:
        result = execute.scored_run(measurement_spec, run, reference, zero)
        for name in ("mdtw", "ka-mdtw"):
            d = result["detectors"][name]
            total = out.setdefault(name, np.zeros((2, 6)))
            total += [d["aligned"], d["in_phase_of"]]
    return {k: v[0] / np.maximum(v[1], 1) for k, v in out.items()}, reference


@pytest.mark.parametrize("task", ["load-manipulation", "snap-fit"])
def test_ka_mdtw_finds_the_phase_where_mdtw_does_not_when_poses_differ(tiny, task, record_property):
    # base-frame force (the load's weight) and tool-frame force (the insertion), measured at poses
    # up to 0.4 rad from the taught ones
    spec = replace(tiny, tasks=(task,), cycle=CLAIMS_CYCLE,
                   variation={**tiny.variation, "pose": [0.4], "timing": [0.0], "jitter": 0.0})
    aligned, reference = _aligned(spec)
    monitored = reference["monitored"]
    ka, plain = aligned["ka-mdtw"][monitored].mean(), aligned["mdtw"][monitored].mean()
    record_property(f"aligned_{task}", {"ka-mdtw": round(ka, 3), "mdtw": round(plain, 3)})
    print(task, "matched at the true point of the phase: KA-mDTW", round(ka, 3), "mDTW", round(plain, 3))
    assert ka > plain


def test_a_zero_lever_joint_in_the_reference_breaks_the_match(tiny, record_property):
    # Places with the wrist turned give joint 4 a lever for the load's weight; a reference taught
    # at places with the wrist straight has none there, and joint 4's match falls apart. lever_min
    # as small as the paper's (no clamp to hide the zero): the reference's noise is scaled up.
    places = np.array([[0.5, 0.9, 0.5, 0.9, 0.7, 0.3]])
    turned = replace(tiny, tasks=("load-manipulation",), cycle=CLAIMS_CYCLE, detectors={**tiny.detectors, "lever_min": 1e-3},
                     variation={**tiny.variation, "pose": [0.1], "timing": [0.0], "jitter": 0.0},
                     poses={"vp6242": {"load-manipulation": {**tiny.poses["vp6242"]["load-manipulation"],
                                                            "targets": places}}})
    straight = replace(turned, poses={"vp6242": {"load-manipulation": {
        **turned.poses["vp6242"]["load-manipulation"], "targets": places * [1, 1, 1, 0, 1, 0]}}})
    with_lever, ref_turned = _aligned(turned)
    without, ref_straight = _aligned(straight, measurement_spec=turned)
    lever = {name: lever_lengths(VP6242_DH, ref["q"])[:, 3].max() for name, ref in
             (("straight", ref_straight), ("turned", ref_turned))}
    assert lever["straight"] < 1e-3 < turned.detectors["lever_min"] * 5 < lever["turned"]
    record_property("joint4_aligned", {"lever in reference": round(with_lever["ka-mdtw"][3], 3),
                                       "zero lever in reference": round(without["ka-mdtw"][3], 3)})
    print("joint 4 KA-mDTW matched at the true point: reference with lever", round(with_lever["ka-mdtw"][3], 3),
          "zero-lever reference", round(without["ka-mdtw"][3], 3))
    assert without["ka-mdtw"][3] < with_lever["ka-mdtw"][3]


def test_cli_reports_a_spec_without_collisions_and_a_missing_spec(tmp_path, capsys, clusters):
    from harness.cli import main
    spec = tmp_path / "one.toml"
    spec.write_text(TINY.replace('tasks = ["load-manipulation", "snap-fit"]', 'tasks = ["snap-fit"]')
                    .replace("collision = 6", "collision = 0").replace("calibrate = 2", "calibrate = 1")
                    .replace("nominal = 2", "nominal = 1").replace("missing-part = 1", "missing-part = 0"))
    assert main(["bench-detect", str(spec), "--scheduler", clusters[1], "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "| snap-fit | ka-mdtw | 0/0 | 0/0 |" in out and (tmp_path / "out" / "detection-vs-force.png").is_file()
    assert main(["bench-detect", str(tmp_path / "missing.toml")]) != 0
    assert "no such file" in capsys.readouterr().err


def test_the_benchmark_monitors_the_joints_the_reference_check_of_commissioning_does(tiny, monkeypatch):
    """The benchmark's joints off for lever-scaled matching are those kamdtw check-reference and
    calibrate switch off: the median lever over the loaded samples, where the task's force acts,
    above usable_lever (not over every sample, nor at or above it). A reference held 60 % of the
    time at a pose where J2 and J5 have levers, unloaded, and loaded at one where they have none:
    over every sample their median lever is the unloaded pose's, over the loaded ones it is ~0."""
    from harness.commission.steps.reference_check import review_reference
    from harness.detect.levers import signed_levers
    unloaded = np.array([0.0, 0.9, 0.6, 0.0, 0.9, 0.0])
    loaded = np.array([1.19, 1.15, -0.779, 0.634, 1.107, 0.978])
    real_cycle = execute._cycle

    def held_poses(spec, run, ctx):
        cycle, rec = real_cycle(spec, run, ctx)
        n = rec.n_samples
        carrying = np.arange(n) >= int(0.6 * n)
        q = np.where(carrying[:, None], loaded, unloaded)
        noise = 0.01 * np.random.default_rng(5).normal(size=q.shape)
        deviation = carrying[:, None] * 20.0 * signed_levers(VP6242_DH, q, (0.0, 0.0, -1.0), 0) + noise
        held = rec.copy()
        for variable, values in (("q", q), ("tau", deviation), ("tauNominal", np.zeros_like(q))):
            held.set_joints(f"joint[k].{variable}", values)
        return cycle, held

    monkeypatch.setattr(execute, "_cycle", held_poses)
    run = next(r for r in plan(tiny) if r.role == "reference" and r.task == "load-manipulation")
    reference = execute.reference_run(tiny, run)
    ctx = execute.context(tiny, run.robot, run.task)
    assert ctx.detector.is_lever_scaled         # the paper's KA-mDTW: the joints it cannot see the force with are off
    checked = review_reference(ctx.detector, reference["q"], reference["deviation"])
    np.testing.assert_array_equal(reference["monitored"], checked.monitored)
    # J2 and J5 off (levers only where unloaded); J3, and J4 at the payload's centre of mass 5 cm beyond
    # the TCP (the load task's tool point), see the weight where it is carried
    assert list(reference["monitored"]) == [False, False, True, True, False, False]


def test_the_benchmark_figures_give_every_detector_its_own_colour_and_dash(tmp_path):
    """Up to 24 series are told apart: 24 distinct colours and markers, and no two series within 5 of each other
    share a dash; every one of today's detectors shows in its own colour in the figure, the legend
    beside the panels, not on them."""
    from types import SimpleNamespace
    from PIL import Image
    from harness._palette import PALETTE, series_style
    from harness.benchmarks.detection.detectors import DETECTORS
    count = len(PALETTE)
    styles = [series_style(i) for i in range(count)]
    assert len({s.color for s in styles}) == count and len({s.marker for s in styles}) == count
    assert all(styles[i].dash != styles[j].dash for i in range(count) for j in range(i + 1, min(i + 5, count)))
    names = list(DETECTORS)
    assert 10 < len(names) <= len(PALETTE)
    bins = [5, 10, 20, 40, 80]
    spec = SimpleNamespace(tasks=("snap-fit",), robots=("vp6242",), collision={"bins": bins},
                           variation={"pose": [0.0, 0.2], "timing": [0.0, 0.1]})
    rows = [{"robot": "vp6242", "task": "snap-fit", "detector": name,
             **{f"rate_{lo:g}-{hi:g}N": "1/2" for lo, hi in zip(bins[:-1], bins[1:])},       # all on one another
             **{f"fa_{key}_{v:g}": "0/2" for key in ("pose", "timing") for v in spec.variation[key]}} for name in names]
    force, _ = metrics.plots({"spec": spec}, tmp_path, rows)
    with Image.open(force) as image:
        pixels = np.asarray(image.convert("RGB"), int)
    for i, name in enumerate(names):
        rgb = np.array([int(PALETTE[i][k:k + 2], 16) for k in (1, 3, 5)])
        assert (np.abs(pixels - rgb).max(axis=2) <= 32).sum() > 30, name      # lines drawn at alpha 0.9



@pytest.mark.parametrize("task", ["load-manipulation", "snap-fit", "drilling"])
def test_the_benchmarks_default_detector_is_the_one_commissioning_builds(task):
    """The benchmark's "default" (and "default-wrench") are the detector `kamdtw commission` builds
    for a built-in cell whose [detector] table gives only the window and lever.min the spec sets:
    the same settings field by field, the tool point (a load's payload centre of mass, where its
    weight acts) included. A benchmark that drifted from the cells' defaults would measure a
    detector no user gets."""
    from harness.benchmarks.detection.detectors import matcher_settings
    from harness.benchmarks.detection.spec import load_spec
    from harness.commission.cell.cell_fmus import detector_settings
    from harness.commission.cell.scenario import load_scenario
    spec = load_spec("default")
    built_in = load_scenario(task)
    ctx = execute.context(spec, built_in.robot, task)
    table = {"window": int(spec.detectors["window"]), "lever_min": float(spec.detectors["lever_min"])}
    for name, changes in (("default", {}), ("default-wrench", {"force_mode": "wrench"})):
        load = task == "load-manipulation"
        # the payload the benchmark's cycles carry: the spec's mass, the robot FMU's centre of mass and inertia
        com, inertia = execute._payload_start(ctx.robot_fmu)
        scenario = replace(built_in, detector={**table, **(changes if load else {})},
                           payload_mass=float(spec.cycle["payload_mass"]), payload_com=tuple(com),
                           payload_inertia=tuple(inertia[np.triu_indices(3)]))
        expected = detector_settings(scenario, ctx.robot)
        benchmark = matcher_settings(ctx.detector, name, spec.step, ctx.task_force_mode)
        # the stated payload's fields are the detector's only with the whole wrench
        fields = [f for f in expected.__dataclass_fields__ if expected.force_mode == "wrench" or not f.startswith("payload_")]
        differ = {}
        for f in fields:
            got, want = getattr(benchmark, f), getattr(expected, f)
            if got != want if isinstance(want, (str, bool)) else np.any(np.abs(np.subtract(got, want)) > 1e-12):
                differ[f] = (got, want)
        assert not differ, f"{name} for {task}: {differ}"
        assert expected.force_mode == {"load-manipulation": "wrench" if changes else "payload"}.get(task, "fixed")
    if task == "load-manipulation":     # the payload's centre of mass, not the TCP
        assert np.hypot(ctx.detector.tool_x - ctx.robot.dh.tool[0], ctx.detector.tool_z - ctx.robot.dh.tool[2]) > 0.01
