"""Reports: the summary's figures, written with matplotlib's object API (the caller's pyplot
state and backend are left as they were), as valid PNG files, every file written whole."""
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
    assert files.html.read_text().count("data:image/png;base64,") == 3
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
