"""Reports: the summary's figures, written with matplotlib's object API (the caller's pyplot
state and backend are left as they were), as valid PNG files, every file written whole."""
import base64
import os

import numpy as np
import pytest

from harness.commission.reports import report
from harness.fmi.record import RunRecord


def synthetic_run(n=400, joints=3, window=20, seed=0):
    """A detector output as the FMU gives it: costs rising after an anomaly at 1.0 s on J2."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, n + 1) * 0.005
    deviation = 0.1 * rng.standard_normal((n, joints))
    deviation[t > 1.0, 1] += 2.0
    cost = np.abs(np.cumsum(deviation, axis=0)) * 0.1
    ready = np.arange(n) >= window
    alarm = (cost > 4.0) & ready[:, None]
    match_start = np.clip(np.arange(n) - window, 0, None)[:, None].repeat(joints, axis=1)
    per_joint = {"deviation": deviation, "lever": 0.3 + 0.01 * rng.standard_normal((n, joints)),
                 "scaled": deviation / 0.3, "cost": cost, "alarm": alarm, "matchStart": match_start,
                 "matchEnd": match_start + window}
    rec = RunRecord.of(t, {f"joint[k].{name}": v for name, v in per_joint.items()}, {"ready": ready})
    ref_dev = 0.1 * rng.standard_normal((n, joints))
    return rec, np.array([0.0, 4.0, 4.0]), [(1.0, 1.1, "collision")], (ref_dev, ref_dev / 0.3), window


@pytest.fixture
def pyplot_in_use():
    """A caller with its own pyplot session: a non-default backend and an open current figure."""
    import matplotlib
    import matplotlib.pyplot as plt
    before = matplotlib.get_backend()
    plt.switch_backend("svg")
    fig = plt.figure()
    yield plt, fig
    plt.close(fig)
    plt.switch_backend(before)


def test_report_leaves_the_callers_pyplot_alone_and_writes_valid_pngs(tmp_path, pyplot_in_use):
    import matplotlib
    from PIL import Image
    plt, fig = pyplot_in_use
    figures_before = plt.get_fignums()
    rec, thresholds, anomalies, reference, window = synthetic_run()
    files = report.write_report(tmp_path, rec, thresholds, anomalies, "synthetic", reference, window)
    assert matplotlib.get_backend() == "svg"
    assert plt.get_fignums() == figures_before and plt.gcf() is fig
    assert sorted(files.figures) == ["cost.png", "match.png", "signals.png"]
    for name, path in files.figures.items():
        assert path == tmp_path / name
        with Image.open(path) as image:
            image.verify()                               # a whole, decodable PNG
        with Image.open(path) as image:
            assert image.format == "PNG" and image.size[0] > 500 and image.size[1] > 300
            assert len(np.unique(np.asarray(image.convert("L")))) > 10   # something is drawn
    assert files.summary.read_text() == files.summary_data.text()
    assert files.summary_data.anomalies[0]["detected"]
    page = files.html.read_text()
    for name, path in files.figures.items():          # each PNG inline, as written
        assert f'<img alt="{name}" src="data:image/png;base64,{base64.b64encode(path.read_bytes()).decode()}"' in page
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cost.png", "match.png", "report.html", "signals.png",
                                                         "summary.txt"]     # no temporary file left


def test_match_figure_needs_the_window():
    rec, thresholds, anomalies, reference, window = synthetic_run()
    assert "match.png" in report.figures(rec, thresholds, anomalies, reference, window=window)
    assert "match.png" not in report.figures(rec, thresholds, anomalies, reference)


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    from harness.commission.files import replacing, write_atomic
    target = write_atomic(tmp_path / "summary.txt", "old\n")
    with pytest.raises(RuntimeError):
        with replacing(target) as tmp:
            tmp.write_text("half a new fi")
            raise RuntimeError("disk full")
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["summary.txt"]
    write_atomic(target, b"new\n")
    assert target.read_text() == "new\n" and os.listdir(tmp_path) == ["summary.txt"]


def _png_height(data: bytes) -> int:
    import io
    from PIL import Image
    with Image.open(io.BytesIO(data)) as image:
        return image.size[1]


def test_cost_figure_and_summary_show_the_task_force_channel_where_the_run_has_one():
    """Lever mode 2's task force channel (force.cost, force.alarm, its threshold constant or a
    profile's force.thresholdNow) is a panel of cost.png below the joints' and a row of the summary;
    a run without the channel (force_threshold None) has neither."""
    rec, thresholds, anomalies, reference, window = synthetic_run()
    rec["force.cost"] = rec["joint[2].cost"] * 3.0
    rec["force.alarm"] = rec["force.cost"] > 9.0
    without = report.figures(rec, thresholds, anomalies, reference, window)
    constant = report.figures(rec, thresholds, anomalies, reference, window, force_threshold=9.0)
    rec["harness.force.thresholdNow"] = np.linspace(5.0, 12.0, len(rec["time"]))
    profiled = report.figures(rec, thresholds, anomalies, reference, window, force_threshold=9.0)
    joints_only = _png_height(without["cost.png"])      # J2 and J3, the joints with a threshold
    assert _png_height(constant["cost.png"]) > joints_only * 1.3
    assert _png_height(profiled["cost.png"]) == _png_height(constant["cost.png"])
    assert profiled["cost.png"] != constant["cost.png"]     # the profile's line, not the constant's
    assert without["signals.png"] == constant["signals.png"]
    summary = report.summarize(rec, thresholds, anomalies, force_threshold=9.0)
    assert summary.force.alarm_samples == int(rec["force.alarm"].sum()) > 0
    row = next(line for line in summary.text().splitlines() if line.startswith("force "))
    assert row.split()[:4] == ["force", "9.000", f"{rec['force.cost'].max():.3f}", str(int(rec["force.alarm"].sum()))]
    assert report.summarize(rec, thresholds, anomalies).force is None
    assert not any(line.startswith("force") for line in report.summarize(rec, thresholds, anomalies).text().splitlines())


def test_an_anomaly_detected_by_the_task_force_alone_says_so():
    rec, thresholds, _, _, _ = synthetic_run()
    rec.set_joints("joint[k].alarm", np.zeros((rec.n_samples, rec.n_joints), bool))
    start = float(rec["time"][210])
    rec["force.cost"] = np.where(rec["time"] >= start, 20.0, 1.0)
    rec["force.alarm"] = rec["force.cost"] > 9.0
    summary = report.summarize(rec, thresholds, [(start, start + 0.05, "pushed")], force_threshold=9.0)
    assert f"pushed at {start:.3f} s: detected after 0 ms on the task force" in summary.text()
    late = rec["force.alarm"] & (rec["time"] > start + 0.05 + report.GRACE)
    assert summary.text().splitlines()[-1] == (f"false alarms: {int(late.sum())} samples, first at "
                                               f"{rec['time'][late][0]:.3f} s")
    unknown = report.summarize(rec, thresholds, None, force_threshold=9.0)     # no events known: alarms
    assert unknown.text().splitlines()[-1] == (f"alarms: {int(rec['force.alarm'].sum())} samples, first at "
                                               f"{start:.3f} s")


# ------------------------------------------------------------------ a long recording on the screen
def _brute_envelope(v, grid):
    """Each bucket's lowest and highest value in the order they came, bucket by bucket."""
    out = []
    for start, size in zip(grid.starts, grid.sizes):
        chunk = v[start:start + size]
        if size == 1:
            out.append(chunk[0])
            continue
        lo, hi = int(np.nanargmin(chunk)), int(np.nanargmax(chunk))
        out += [chunk[lo], chunk[hi]] if lo <= hi else [chunk[hi], chunk[lo]]
    return np.array(out)


def test_a_long_signal_is_shown_as_its_buckets_extremes_and_every_sample_near_an_event():
    from harness.commission.reports import decimate
    rng = np.random.default_rng(3)
    n = 200_000
    t = np.arange(n) * 0.008
    v = rng.standard_normal(n)
    v[123_457] = 50.0                       # a one-sample spike far from any event
    v[:100] = np.nan                        # not ready yet
    grid = decimate.display_grid(t, [(800.0, 800.25)], buckets=1000)
    shown = decimate.envelope(v, grid)
    assert len(shown) == len(grid.x) < 2 * 1000 + (2 * decimate.DETAIL_SECONDS + 0.25) / 0.008 + 10
    np.testing.assert_array_equal(shown, _brute_envelope(v, grid))
    assert shown.max() == 50.0 and grid.x[np.argmax(np.nan_to_num(shown, nan=-1))] <= t[123_457]
    near = (t >= 800.0 - decimate.DETAIL_SECONDS) & (t <= 800.25 + decimate.DETAIL_SECONDS)
    np.testing.assert_array_equal(np.isin(t[near], grid.x), True)      # every sample there, as it is
    alarm = np.zeros(n, bool)
    alarm[[5000, 5001, 150_000]] = True
    at, peaks = decimate.marks(alarm, v, grid)
    buckets = np.searchsorted(grid.starts, [5000, 150_000], "right") - 1
    assert len(at) == len(set(buckets)) == 2 and set(at) <= {5000, 5001, 150_000}
    assert peaks[0] == max(v[5000], v[5001])
    small = decimate.display_grid(t[:1500])         # a short run: every sample, unchanged
    np.testing.assert_array_equal(decimate.envelope(v[:1500], small), v[:1500])
    np.testing.assert_array_equal(small.x, t[:1500])


def test_the_report_names_each_signals_unit_as_the_recording_gives_it(tmp_path):
    rec, thresholds, anomalies, reference, window = synthetic_run()
    torque = report.report_data(rec, thresholds, anomalies, parameters={"lever.mode": 0})
    assert (torque.unit, torque.cost_unit, torque.force_unit) == ("N·m", "N", "N")
    residual = report.report_data(rec, thresholds, anomalies, parameters={"lever.mode": 2})
    assert residual.cost_unit == "N·m"
    current = report.report_data(rec, thresholds, anomalies, unit="A", parameters={"lever.mode": 1})
    assert (current.unit, current.cost_unit) == ("A", "A/m")
    assert report.report_data(rec, thresholds, anomalies, unit="A", parameters={"method": 1}).cost_unit == "A"
    files = report.write_report(tmp_path, rec, thresholds, anomalies, "in amperes", reference, window, unit="A")
    page = files.html.read_text()
    assert "deviation [A]" in page and "cost [A/m]" in page and "N·m" not in page


def test_the_verdict_says_detected_missed_false_alarms_or_alarms():
    from harness.commission.reports.report_page import verdict
    from harness.commission.reports.report_contents import FalseAlarmRate
    rec, thresholds, anomalies, _, _ = synthetic_run()
    t = rec["time"]

    def judged(rec, anomalies, **kw):
        data = report.report_data(rec, thresholds, anomalies, **kw)
        return verdict(data, report.summary_of(data))
    # the synthetic run's J2 alarms from its anomaly on: detected, then alarms past the grace: false alarms
    alarm = rec.joints("joint[k].alarm").astype(bool)
    late = alarm.any(axis=1) & (t > 1.1 + report.GRACE)
    assert late.any()
    v = judged(rec, anomalies)
    assert v.level == "warn" and v.headline == "Detected 1 of 1 events, and false alarms on J2"
    assert f"{int(late.sum())} false-alarm samples outside every event on J2, the first at {t[late][0]:.3f} s." in v.lines
    clean = rec.copy()
    clean.set_joints("joint[k].alarm", alarm & ~late[:, None])
    first = np.flatnonzero((alarm & ~late[:, None]).any(axis=1))[0]
    v = judged(clean, anomalies, false_alarms=FalseAlarmRate(0.001, 0.05, 0.3))
    assert v.level == "good" and v.headline == (f"Detected: collision at 1.000 s, after {1000 * (t[first] - 1.0):.0f} ms "
                                                "on J2; no false alarm")
    assert v.lines[-1] == ("The thresholds' calibration (leave one run out) expects false alarms in 0.100 % of samples "
                           "and 5 % of cycles, at most 30 % of cycles (95 % upper bound).")
    quiet = rec.copy()
    quiet.set_joints("joint[k].alarm", np.zeros_like(alarm))
    v = judged(quiet, anomalies)
    assert v.level == "bad" and v.headline == "Missed: 1 of 1 events (collision)"
    assert judged(quiet, None).headline == "No alarm" and judged(quiet, []).headline == "No alarm, none expected"
    v = judged(rec, None)
    first_any = t[alarm.any(axis=1)][0]
    assert v.level == "warn" and v.headline == (f"Alarms on J2, the first at {first_any:.3f} s (the recording's events "
                                                "are not known)")
    assert judged(rec, []).level == "bad"          # alarms where nothing was to be detected


def test_a_zero_lever_is_drawn_flat_and_the_cost_on_a_log_scale_where_it_spans_decades():
    from matplotlib.figure import Figure
    rec, thresholds, anomalies, _, _ = synthetic_run()
    rec["joint[3].lever"] = 1e-17 * np.random.default_rng(1).standard_normal(len(rec["time"]))   # a zero lever's rounding
    data = report.report_data(rec, thresholds, anomalies)
    drawn = []
    real_savefig = Figure.savefig

    def keep(fig, *args, **kwargs):
        drawn.append(fig)
        return real_savefig(fig, *args, **kwargs)
    Figure.savefig = keep
    try:
        report.figure_pngs(data)
    finally:
        Figure.savefig = real_savefig
    signals, cost = drawn
    lever_axes = [ax for ax in signals.axes if ax.get_ylabel() == "lever [mm]"]
    assert [ax.get_ylim() for ax in lever_axes][1] == (-0.05, 1.0)       # J3 (the second shown): flat, no noise axis
    assert lever_axes[0].get_ylim()[1] > 250                            # J2's real lever, in mm
    peak = rec.joints("joint[k].cost")[rec["ready"].astype(bool), 1]
    assert peak.max() > 100 * peak[peak > 0].min()
    scales = [ax.get_yscale() for ax in cost.axes]
    assert scales[0] == "log"
    labels = [t.get_text() for t in cost.legends[0].get_texts()]
    assert labels == ["cost", "threshold", "alarm", "anomaly: collision"]
    assert [ax.get_ylabel() for ax in cost.axes] == ["J2 cost\n[N]", "J3 cost\n[N]"]
