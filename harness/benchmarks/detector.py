"""`kamdtw bench detector`: the detector step (the FMU's fast matchers) against the plain C
recomputation, numpy and dtaidistance, in the same run. Nothing here asserts a time."""
from __future__ import annotations

import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..detect.cell_detector import DETECTOR_DEFAULTS
from .stats import machine, median_spread


def cell_signals(n: int, seed: int, places: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Realistic detector input: a VP-6242 going from a pick to `places` place positions and back,
    a 2 kg load carried on the way out, torque deviations J^T m g plus noise (n samples)."""
    from ..model.dh import joint_axes
    from ..model.robots import VP6242_DH
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    segment = (t * 2 * places) % 2.0
    phase = np.floor(t * 2 * places).astype(int) // 2
    targets = rng.uniform(-0.6, 0.6, (places + 1, 6)) + np.array([0, 0.9, 0.6, 0, 0.9, 0])
    s = np.where(segment < 1.0, segment, 2.0 - segment)
    smooth = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    pick = np.array([0.0, 0.9, 0.6, 0.0, 0.9, 0.0])
    q = pick + smooth[:, None] * (targets[np.minimum(phase, places)] - pick)
    carrying = segment < 1.0
    dev = np.empty_like(q)
    for i in range(n):
        dirs, points, T = joint_axes(VP6242_DH, q[i])
        dev[i] = (2.0 * 9.81 * carrying[i]) * np.einsum("ij,ij->i", dirs, np.cross(T[:3, 3] - points, [0, 0, -1.0]))
    return q, dev + 0.05 * rng.normal(size=dev.shape)


# The cell files' default for a load: the residual channels and the task force's (lever.mode 2), the
# payload's levers from the motion (force.mode 1), the median of three of each channel (the cells'
# deviation_filter); the paper's mode is lever.mode 0, force.mode 0.
DEFAULT_LOAD = {"lever_mode": DETECTOR_DEFAULTS["lever_mode"], "force_mode": "payload",
                "deviation_filter": DETECTOR_DEFAULTS["deviation_filter"]}
# The same with the payload's whole wrench (force.mode 2): cell_signals' 2 kg load, its centre of
# mass 5 cm along the tool's z, the inertia of a 10 cm cube about it.
WRENCH_LOAD = {**DEFAULT_LOAD, "force_mode": "wrench", "payload_mass": 2.0, "payload_com_z": 0.05,
               "payload_inertia_xx": 2.0 * 0.01 / 6, "payload_inertia_yy": 2.0 * 0.01 / 6,
               "payload_inertia_zz": 2.0 * 0.01 / 6}


def _time_steps(step, inputs, repeats: int) -> list[float]:
    times = []
    for q, d in inputs[:repeats]:
        t0 = time.perf_counter()
        step(q, d)
        times.append(time.perf_counter() - t0)
    return times


def bench_detector(windows: Sequence[int] = (64, 128, 256), lengths: Sequence[int] = (1024, 4096, 16384), steps: int = 60,
                   slow_steps: int = 3) -> list[dict]:
    """Per-step times (6 joints) of the fast C step (the matcher the FMU picks on this CPU, through the
    FMU's fmi2DoStep in the paper's mode, in the default load configuration and in it with the
    payload's whole wrench (force.mode 2), and the library
    directly; and the portable lanes matcher) and of the baselines: the plain C O(m n)
    recomputation, the numpy implementation, and dtaidistance's subsequence alignment; the fast C
    step against itself with the strips' pruning off, in the paper's mode and the default load
    configuration, with the share of cells the pruned step computed; plus the memory of one detector.
    The C steps and the FMUs run in turns, sample by sample, so that a slow spell of a shared machine
    falls on all alike."""
    try:
        from dtaidistance.subsequence.dtw import subsequence_alignment
    except ImportError:
        raise RuntimeError("the detector benchmark compares with dtaidistance: pip install '.[test]'") from None

    from ..detect.native_detector import CoreDetector, strips_prune, strips_supported
    from ..detect.reference import write_reference
    from ..detect.twin import Detector
    from ..fmi.build import build_fmu
    from ..fmi.detector_settings import DetectorSettings
    from ..fmi.driver import Fmu
    from ..model.robots import VP6242_DH

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        fmu_path = build_fmu("KaMdtwDetector", tmp)
        for n in lengths:
            q_ref, dev_ref = cell_signals(n, seed=1)
            ref_file = write_reference(Path(tmp) / f"ref{n}.csv", q_ref, dev_ref)
            for m in windows:
                q, dev = cell_signals(n, seed=2)
                start = n // 3                               # monitor in the middle of a cycle
                warm = [(q[i], dev[i]) for i in range(start - m, start)]
                timed = [(q[i], dev[i]) for i in range(start, start + steps)]
                row: dict = {"m": m, "n": n}
                # the AVX2 strips too, where the CPU runs them (beside AVX-512 or instead of it)
                avx2 = ("strips-avx2",) if strips_supported("strips-avx2") else ()
                paper = DetectorSettings.for_chain(VP6242_DH, window=m, lever_min=0.02)
                for matcher in ("lanes", "plain") + avx2:      # one thread each: the matchers themselves
                    det = CoreDetector(paper.replace(reference_capacity=n, matcher=matcher, threads=1))
                    det.set_reference(q_ref, dev_ref)
                    for a, b in warm:
                        det.step(a, b)
                    count = max(slow_steps * 3, 10) if matcher == "plain" else steps
                    row[matcher] = median_spread(_time_steps(det.step, timed, count))
                    det.close()
                det = CoreDetector(paper.replace(reference_capacity=n))
                row["matcher"], row["memory"], row["threads"] = det.matcher, det.memory(), det.threads
                # what the pruning saves: the C step with one thread (the work itself, not the helpers'
                # waits) against itself unpruned (the strips ignoring their bounds), in the paper's mode
                # and the default load configuration, in the same turns
                one = paper.replace(reference_capacity=n, threads=1)
                cores = {"auto": det, "C 1 thread": CoreDetector(one), "C 1 thread unpruned": CoreDetector(one),
                         "C default": CoreDetector(one.replace(**DEFAULT_LOAD)),
                         "C default unpruned": CoreDetector(one.replace(**DEFAULT_LOAD))}
                for core in cores.values():
                    core.set_reference(q_ref, dev_ref)
                cells: dict[str, list[float]] = {name: [] for name in cores}
                common = paper.replace(reference_file=str(ref_file))
                # the FMU as it comes (threads auto) and with one thread, in both modes
                with Fmu(fmu_path, start_values=common.to_params()) as paper_fmu, \
                        Fmu(fmu_path, start_values=common.replace(**DEFAULT_LOAD).to_params()) as default, \
                        Fmu(fmu_path, start_values=common.replace(**WRENCH_LOAD).to_params()) as wrench, \
                        Fmu(fmu_path, start_values=common.replace(threads=1).to_params()) as paper_one, \
                        Fmu(fmu_path, start_values=common.replace(**DEFAULT_LOAD, threads=1).to_params()) as default_one:
                    names = [f"joint[{k + 1}].{v}" for v in ("q", "tau") for k in range(6)]
                    vrs = [paper_fmu.variables[x].valueReference for x in names]
                    fmus = (("auto", None), ("fmu", paper_fmu), ("fmu default", default), ("fmu wrench", wrench),
                            ("fmu 1 thread", paper_one), ("fmu default 1 thread", default_one),
                            ("C 1 thread", None), ("C 1 thread unpruned", None), ("C default", None),
                            ("C default unpruned", None))
                    times: dict[str, list[float]] = {name: [] for name, _ in fmus}
                    for i, (a, b) in enumerate(warm + timed):
                        for name, fmu in fmus:
                            if fmu is not None:
                                fmu.slave.setReal(vrs, list(a) + list(b))
                            strips_prune(not name.endswith("unpruned"))   # the library's strips, not the FMUs'
                            t0 = time.perf_counter()
                            if fmu is None:
                                result = cores[name].step(a, b)
                            else:
                                fmu.slave.doStep(currentCommunicationPoint=i * 0.008, communicationStepSize=0.008)
                            if i >= len(warm):
                                times[name].append(time.perf_counter() - t0)
                                if fmu is None:
                                    cells[name].append(result.cells)
                            strips_prune(True)
                    row.update({name: median_spread(t) for name, t in times.items()})
                # the share of the matrices' cells the pruned steps computed
                row["cells"] = {mode: float(np.sum(cells[pruned]) / np.sum(cells[unpruned]))
                                for mode, pruned, unpruned in (("paper", "C 1 thread", "C 1 thread unpruned"),
                                                               ("default", "C default", "C default unpruned"))}
                for core in cores.values():
                    core.close()
                twin = Detector(paper)
                twin.set_reference(q_ref, dev_ref)
                for _, b in warm[:-1]:
                    twin._scaled.append(b)          # any values: only the timing of full steps is measured
                    twin._raw.append(b)
                row["numpy"] = median_spread(_time_steps(twin.step, timed, slow_steps))
                # dtaidistance: the same subsequence search on the same scaled signals, 6 joints
                ref_scaled = twin.reference_scaled
                window_scaled = np.array(twin._scaled)

                def dtai_step(a, b, window_scaled=window_scaled, ref_scaled=ref_scaled):
                    for k in range(6):
                        subsequence_alignment(window_scaled[:, k], ref_scaled[:, k], use_c=True).best_match()
                row["dtaidistance"] = median_spread(_time_steps(dtai_step, timed, slow_steps))
                rows.append(row)
    return rows


CYCLES = {"Franka FCI": 1e-3, "UR RTDE": 2e-3, "KUKA RSI / ABB EGM": 4e-3, "Denso b-CAP": 8e-3}


def main_detector(quick: bool = False) -> None:
    """Measure and print the detector step table (quick: fewer sizes)."""
    windows, lengths = ((64, 256), (1024, 4096)) if quick else ((64, 128, 256), (1024, 4096, 16384))
    print_detector_rows(bench_detector(windows, lengths))


def print_detector_rows(rows: list[dict]) -> None:
    """bench_detector's rows as a table of per-step times and ratios."""
    print("KaMdtwDetector step, 6 joints, realistic signals (VP-6242 load manipulation); per-step times in ms, "
          "median (interquartile spread)")
    print(f"machine: {machine()}")
    print(f"fast C: the {rows[0]['matcher']} matcher, as the FMU runs it here; lanes C: the portable one; "
          "AVX2 C: the strips in AVX2 registers (- where the CPU has no AVX2)")
    print("FMU doStep: the paper's mode (lever.mode 0, force.mode 0); FMU default: the cell files' default for a "
          "load (lever.mode 2, force.mode 1, deviation.filter 2), default/paper the ratio of the two; FMU wrench: "
          "the default with force.mode 2 (the payload's whole wrench), wrench/default its ratio (fast C and the FMUs in turns); "
          f"the FMUs with threads = 0 (auto: {rows[0]['threads']} here at the largest sizes), and the paper's and the "
          "default with one thread (1 thread, and 1 thread/auto the ratio); every other column one thread")
    head = f"{'m':>4} {'n':>6} {'fast C':>13} {'FMU doStep':>13} {'FMU default':>13} {'default/paper':>13}" \
           f" {'FMU wrench':>13} {'wrench/default':>14}" \
           f" {'FMU 1 thread':>13} {'default 1 th.':>13} {'1 thread/auto':>13}" \
           f" {'AVX2 C':>13} {'lanes C':>13} {'plain C':>13}" \
           f" {'numpy':>13} {'dtaidistance':>13} {'lanes/fast':>10} {'plain/fast':>10} {'numpy/fast':>10}" \
           f" {'dtai/fast':>10} {'memory':>9}"
    print(head)
    def fmt(s):
        return f"{1000 * s[0]:7.3f} ({100 * s[1]:3.0f}%)" if s else "-"
    for r in rows:
        f = r["auto"][0]
        print(f"{r['m']:>4} {r['n']:>6} {fmt(r['auto']):>13} {fmt(r['fmu']):>13} {fmt(r['fmu default']):>13} "
              f"{r['fmu default'][0] / r['fmu'][0]:13.2f} {fmt(r['fmu wrench']):>13} "
              f"{r['fmu wrench'][0] / r['fmu default'][0]:14.2f} {fmt(r['fmu 1 thread']):>13} "
              f"{fmt(r['fmu default 1 thread']):>13} {r['fmu default 1 thread'][0] / r['fmu default'][0]:13.2f} "
              f"{fmt(r.get('strips-avx2')):>13} "
              f"{fmt(r['lanes']):>13} {fmt(r['plain']):>13} {fmt(r['numpy']):>13} {fmt(r['dtaidistance']):>13} "
              f"{r['lanes'][0] / f:10.1f} {r['plain'][0] / f:10.1f} {r['numpy'][0] / f:10.0f} "
              f"{r['dtaidistance'][0] / f:10.1f} {r['memory'] / 2 ** 20:7.2f} MB")
    print("pruning (strips.h): the C step with one thread in the paper's mode (C paper) and in the default load "
          "configuration (C default), each against itself unpruned in the same turns; cells: the share of the "
          "matrices' cells the pruned step computed")
    head = f"{'m':>4} {'n':>6} {'C paper':>13} {'unpruned':>13} {'pruned/unpr.':>12} {'cells':>6}" \
           f" {'C default':>13} {'unpruned':>13} {'pruned/unpr.':>12} {'cells':>6}"
    print(head)
    for r in rows:
        print(f"{r['m']:>4} {r['n']:>6} {fmt(r['C 1 thread']):>13} {fmt(r['C 1 thread unpruned']):>13} "
              f"{r['C 1 thread'][0] / r['C 1 thread unpruned'][0]:12.2f} {100 * r['cells']['paper']:5.0f}% "
              f"{fmt(r['C default']):>13} {fmt(r['C default unpruned']):>13} "
              f"{r['C default'][0] / r['C default unpruned'][0]:12.2f} {100 * r['cells']['default']:5.0f}%")
    print("controller cycles met by the median FMU doStep (paper's mode; default load configuration; "
          "each with one thread):")
    for r in rows:
        met = [", ".join(name for name, cycle in CYCLES.items() if r[key][0] <= cycle) or "none"
               for key in ("fmu", "fmu default", "fmu 1 thread", "fmu default 1 thread")]
        print(f"  m = {r['m']:>3}, n = {r['n']:>5}: {met[0]}; {met[1]} (one thread: {met[2]}; {met[3]})")
