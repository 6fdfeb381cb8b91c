"""The benchmarks run end to end on tiny sizes and report what they claim to (no time is asserted:
the figures are for reading, side by side from the same run)."""
import math

from harness.benchmarks import detector as bench_detector, robot as bench_robot


def test_detector_bench_reports_every_implementation_and_the_memory(capsys):
    rows = bench_detector.bench_detector(windows=(8,), lengths=(64,), steps=4, slow_steps=1)
    assert len(rows) == 1
    row = rows[0]
    for name in ("auto", "fmu", "fmu default", "fmu wrench", "C 1 thread", "C 1 thread unpruned", "C default",
                 "C default unpruned", "lanes", "plain", "numpy", "dtaidistance"):
        median, spread = row[name]
        assert median > 0 and math.isfinite(spread), name
    assert row["matcher"] in ("strips", "strips-avx2", "lanes")
    assert row["memory"] > 0
    assert all(0 < share <= 1 for share in row["cells"].values())      # pruning computes no more cells
    bench_detector.print_detector_rows(rows)
    printed = capsys.readouterr().out
    assert f"the {row['matcher']} matcher" in printed and "controller cycles met" in printed
    assert "   8     64 " in printed and "default/paper" in printed and "wrench/default" in printed
    assert "pruned/unpr." in printed


def test_robot_bench_reports_real_time_factors_against_pinocchio(capsys):
    rows = bench_robot.bench_robot(simulated=0.2, repeats=2)
    starts = ("RobotDynamics FMU, doStep 0.1 s", "RobotDynamics FMU at 8 ms", "pinocchio: Python loop of aba",
              "pinocchio: Python loop of rnea")
    assert len(rows) == len(starts) and all(r["label"].startswith(s) for r, s in zip(rows, starts))
    for r in rows:
        assert r["median_s"] > 0 and r["realtime"] == 0.2 / r["median_s"]
    bench_robot.print_rows("robot", rows, baseline=2)
    assert "x baseline" in capsys.readouterr().out
