"""The README's main command: its claims hold (no false alarm on other place positions, an alarm
shortly after an injected collision and none before it)."""
import numpy as np

from harness.demo import STEP, run_demo


def test_demo_cell_claims(tmp_path, capsys):
    results = run_demo(out_dir=tmp_path, seed=1)
    assert (tmp_path / "KaMdtwDetector.fmu").exists() and (tmp_path / "reference.csv").exists()
    assert results["threshold"][1] > 0 and results["threshold"][0] == 0     # J2 monitored, J1 cannot see a load
    assert not results["other places"]["anyAlarm"].any()
    alarm_times = np.flatnonzero(results["collision"]["anyAlarm"]) * STEP
    assert len(alarm_times) > 0 and alarm_times.min() >= 3.3 - STEP       # nothing before the hit
    assert alarm_times.min() - 3.3 < 0.1                                  # detected within 100 ms
    assert "alarm after" in capsys.readouterr().out
