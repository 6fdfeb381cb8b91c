"""harness.detect.matched says what the detector matches: held to the FMU's own joint[k].scaled,
joint[k].lever and force.estimate in every mode combination (lever modes x force modes x frames,
both methods), with the built-in load cell's tool point (the payload's centre of mass, not the DH
flange); the C core's binding (CoreDetector), which takes the same settings, gives the FMU's
outputs too, and so does the numpy twin."""
import itertools

import numpy as np
import pytest

from harness.commission.cell.cell_fmus import detector_settings
from harness.commission.cell.robot_table import scenario_robot
from harness.commission.cell.scenario import load_scenario
from harness.detect.native_detector import CoreDetector
from harness.detect.matched import matched
from harness.detect.reference import write_reference
from harness.detect.twin import Detector, run_detector
from harness.fmi.detector_settings import DEVIATION_FILTERS, FORCE_CHANNELS, LEVER_MODES, METHODS, VELOCITY_SOURCES
from test_force_mode import payload_cycle

# force mode and frame: the payload's levers are a base-frame load's only (the FMU refuses a tool frame)
FORCES = [("fixed", "base"), ("fixed", "tool"), ("payload", "base")]
COMBINATIONS = [(method, lever, force, frame, source, "force", "none")
                for method, lever, (force, frame), source in itertools.product(METHODS, LEVER_MODES, FORCES,
                                                                                VELOCITY_SOURCES)
                if not (force == "fixed" and source == "inputs")]     # velocity.source matters to the payload only
# what the force channel matches, and the deviations' filter: with the channel (KA-mDTW, residual) in each
# force mode and frame, and the filter with the paper's clamp too
COMBINATIONS += [("ka-mdtw", "residual", force, frame, "inputs" if force == "payload" else "estimate", channel, filtered)
                 for (force, frame), channel, filtered in itertools.product(FORCES, FORCE_CHANNELS, DEVIATION_FILTERS)
                 if (channel, filtered) != ("force", "none")]
COMBINATIONS += [("ka-mdtw", "clamp", "fixed", "base", "estimate", "force", "median3"),
                 ("mdtw", "clamp", "fixed", "base", "estimate", "force", "median3")]


@pytest.fixture(scope="module")
def load_cell():
    scenario = load_scenario("load-manipulation")
    return detector_settings(scenario, scenario_robot(scenario))


def settings_for(cell, method, lever, force, frame, source, channel, filtered):
    direction = {"base": (0.0, 0.0, -1.0), "tool": (0.0, 0.3, 1.0)}[frame]
    return cell.replace(method=method, lever_mode=lever, force_mode=force, force_frame=frame, force_x=direction[0],
                        force_y=direction[1], force_z=direction[2], velocity_source=source, window=20,
                        lever_min=0.02, force_channel=channel, deviation_filter=filtered)


def test_the_cell_has_its_own_tool_point(load_cell):
    # the load cell's detector measures the levers at the payload's centre of mass, not at the flange
    assert load_cell.tool_z != scenario_robot(load_scenario("load-manipulation")).dh.tool[2]
    assert (load_cell.force_mode, load_cell.lever_mode) == ("payload", "residual")     # the cell files' default


@pytest.mark.parametrize("method,lever,force,frame,source,channel,filtered", COMBINATIONS)
def test_matched_is_what_the_fmu_matches(detector_fmu, tmp_path, load_cell, method, lever, force, frame, source,
                                         channel, filtered):
    settings = settings_for(load_cell, method, lever, force, frame, source, channel, filtered)
    q_ref, _, _, dev_ref = payload_cycle(n=80, seed=3)
    q, qd, qdd, dev = payload_cycle(n=50, seed=4)
    dev[[12, 30], [1, 2]] += 40.0               # glitches of one sample, which the filter takes out
    reference = write_reference(tmp_path / "reference.csv", q_ref, dev_ref)
    settings = settings.replace(reference_file=str(reference))
    out = run_detector(detector_fmu, q, dev, parameters=settings.to_params(), qd=qd, qdd=qdd,
                       outputs=("lever", "scaled", "cost", "matchEnd", "deviation"))
    seen = matched(settings, q, dev, qd, qdd, inputs=True)
    np.testing.assert_allclose(seen.lever, out.joints("joint[k].lever"), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(seen.scaled, out.joints("joint[k].scaled"), rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(seen.force, out["force.estimate"], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(seen.force_scaled, out["force.scaled"], rtol=1e-8, atol=1e-9)
    # the filter is numpy's median of each sample and the two before it (the first standing in before it)
    padded = np.concatenate([dev[:1], dev[:1], dev])
    expected = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0) if filtered == "median3" else dev
    np.testing.assert_array_equal(out.joints("joint[k].deviation"), expected)
    # a reference (no qd, qdd: estimated from its q) is matched as the FMU holds it: its window's
    # costs against it are the FMU's where the twin stepped through the same samples
    twin, core = Detector(settings), CoreDetector(settings.replace(reference_capacity=200))
    twin.set_reference(q_ref, dev_ref)
    core.set_reference(q_ref, dev_ref)
    np.testing.assert_allclose(twin.reference_scaled, matched(settings, q_ref, dev_ref).scaled, rtol=1e-12, atol=1e-12)
    for s in range(len(q)):
        a, b = twin.step(q[s], dev[s], qd[s], qdd[s]), core.step(q[s], dev[s], qd[s], qdd[s])
        for r in (a, b):
            np.testing.assert_allclose(r.scaled, out.joints("joint[k].scaled")[s], rtol=1e-8, atol=1e-9)
            np.testing.assert_allclose(r.lever, out.joints("joint[k].lever")[s], rtol=1e-9, atol=1e-12)
            assert r.force_estimate == pytest.approx(out["force.estimate"][s], rel=1e-8, abs=1e-9)
            assert r.force_scaled == pytest.approx(out["force.scaled"][s], rel=1e-8, abs=1e-9)
            assert r.ready == bool(out["ready"][s])
            np.testing.assert_allclose(r.cost, out.joints("joint[k].cost")[s], rtol=1e-6, atol=1e-7)
        # the C core is the FMU's own code: its matches and its force channel are the FMU's exactly
        np.testing.assert_array_equal(b.cost, out.joints("joint[k].cost")[s])
        np.testing.assert_array_equal(b.match_end, out.joints("joint[k].matchEnd")[s])
        assert (b.force_match is not None) == (settings.has_force_channel and b.ready)
        if b.force_match is not None:
            assert (b.force_match.cost, b.force_match.end) == (out["force.cost"][s], out["force.matchEnd"][s])
    core.close()
