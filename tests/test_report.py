"""Reports: the summary's figures, written with matplotlib's object API (the caller's pyplot
state and backend are left as they were), as valid PNG files, every file written whole."""
import base64
import os

import numpy as np
import pytest

from harness.commission import report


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
    rec = {"time": t, "deviation": deviation, "lever": 0.3 + 0.01 * rng.standard_normal((n, joints)),
           "scaled": deviation / 0.3, "cost": cost, "ready": ready, "alarm": alarm,
           "matchStart": match_start, "matchEnd": match_start + window}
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
    rec["force.cost"] = rec["cost"][:, 1] * 3.0
    rec["force.alarm"] = rec["force.cost"] > 9.0
    without = report.figures(rec, thresholds, anomalies, reference, window)
    constant = report.figures(rec, thresholds, anomalies, reference, window, force_threshold=9.0)
    rec["force.thresholdNow"] = np.linspace(5.0, 12.0, len(rec["time"]))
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
    rec["alarm"][:] = False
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
