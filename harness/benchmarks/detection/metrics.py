"""What a benchmark measured, per detector, task type and anomaly class: detection rate per force
bin and the smallest force detected at >= 95 %, delays, false alarms against the variation, and
for the matchers whether the matched section lies in the true task phase. Written as CSV, a
Markdown table and figures (matplotlib's Figure API, no pyplot state)."""
from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..._palette import series_style
from .detectors import detectors_of
from .spec import MATCHERS

RATE_FOR_FORCE = 0.95
ALL = "all"


def run_rows(result: dict) -> list[dict]:
    """One row per scored run and detector, in run-index order."""
    rows = []
    for s in result["scored"]:
        run = s["run"]
        monitored = result["references"][(run.robot, run.task)]["monitored"]
        for name in detectors_of(result["spec"]):
            d = s["detectors"][name]
            row = {"run": run.index, "robot": run.robot, "task": run.task, "class": run.role, "detector": name,
                   "pose_level": s["pose_level"], "timing_level": s["timing_level"], "force_N": round(s["force"], 3),
                   "location": s["location"], "duration_s": round(s["duration_s"], 4),
                   "speed": round(s["notes"]["speed"], 4), "dwell_factor": round(s["notes"]["dwell_factor"], 4),
                   "pause_s": round(s["notes"].get("pause_s", 0.0), 4), "noise_Nm": round(s["notes"]["noise"], 4),
                   "alarm_cycle": int(d["alarm_cycle"]), "alarms": d["alarms"],
                   "detected": "" if "detected" not in d else int(d["detected"]),
                   "delay_samples": "" if "detected" not in d else d["delay_samples"],
                   "delay_ms": "" if "detected" not in d or not d["detected"] else round(d["delay_ms"], 3),
                   "early_alarm": "" if "early_alarm" not in d else int(d["early_alarm"]),
                   "in_phase": "", "aligned": "", "in_phase_of": ""}
            if name in MATCHERS:
                for key in ("in_phase", "aligned", "in_phase_of"):
                    row[key] = int(d[key][monitored].sum())
            if "artefacts" in s:
                row.update(_artefact_columns(s, name, d))
            rows.append(row)
    return rows


def _by_artefact_text(by: dict) -> str:
    """{kind: {channel: samples}} as "glitch: F 12, J2 3; stop-transient: J3 2" (kinds and channels in order)."""
    from .execute import ATTRIBUTION
    kinds = [k for k in (*ATTRIBUTION, "elsewhere") if k in by]
    return "; ".join(f"{k}: " + ", ".join(f"{c} {by[k][c]}" for c in sorted(by[k], key=_channel_order))
                     for k in kinds)


def _channel_order(label: str) -> tuple:
    return (1, 0) if label == "F" else (0, int(label[1:]))


def _artefact_columns(scored: dict, name: str, clean: dict) -> dict:
    """A run row's columns of the same cycle with the spec's artefacts (art_*), beside the clean ones."""
    a = scored["artefacts"]["detectors"][name]
    injected = scored["artefacts"]["injected"]
    kinds = []
    for item in injected:
        text = item.kind + (f" J{item.joints[0] + 1}@{item.first}" if item.kind == "glitch" else "")
        if text not in kinds:
            kinds.append(text)
    return {"alarm_samples": clean["alarm_samples"], "artefacts": "; ".join(kinds),
            "art_duration_s": round(scored["artefacts"]["duration_s"], 4), "art_alarm_cycle": int(a["alarm_cycle"]),
            "art_alarms": a["alarms"], "art_alarm_samples": a["alarm_samples"],
            "art_detected": "" if "detected" not in a else int(a["detected"]),
            "art_delay_samples": "" if "detected" not in a else a["delay_samples"],
            "art_delay_ms": "" if "detected" not in a or not a["detected"] else round(a["delay_ms"], 3),
            "art_early_alarm": "" if "early_alarm" not in a else int(a["early_alarm"]),
            "art_alarms_by_artefact": _by_artefact_text(a["by_artefact"]), "_by_artefact": a["by_artefact"]}


def _select(rows, robot, task, detector, klass=None):
    return [r for r in rows if (robot == ALL or r["robot"] == robot) and r["task"] == task and
            r["detector"] == detector and (klass is None or r["class"] == klass)]


def _delays(rows):
    samples = [r["delay_samples"] for r in rows if r["detected"] == 1]
    ms = [r["delay_ms"] for r in rows if r["detected"] == 1]
    if not samples:
        return {"delay_median_samples": "", "delay_worst_samples": "", "delay_median_ms": "", "delay_worst_ms": ""}
    return {"delay_median_samples": float(np.median(samples)), "delay_worst_samples": int(max(samples)),
            "delay_median_ms": round(float(np.median(ms)), 1), "delay_worst_ms": round(float(max(ms)), 1)}


def force_rates(rows: list[dict], bins: Sequence[float]) -> list[tuple[int, int]]:
    """(detected, of) per force bin."""
    out = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        inside = [r for r in rows if lo <= r["force_N"] < hi or (hi == bins[-1] and r["force_N"] == hi)]
        out.append((sum(r["detected"] for r in inside), len(inside)))
    return out


def smallest_force(rates: list[tuple[int, int]], bins: Sequence[float]) -> float | None:
    """The lower edge of the lightest force bin from which every heavier bin (with samples) is
    detected at >= 95 %; None if even the heaviest is not."""
    edge = None
    for (hit, of), lo in reversed(list(zip(rates, bins[:-1]))):
        if of == 0:
            continue
        if hit / of < RATE_FOR_FORCE:
            break
        edge = lo
    return edge


def summary(result: dict, rows: list[dict] | None = None) -> list[dict]:
    """Per robot (and all robots), task and detector: every metric, one row."""
    spec = result["spec"]
    rows = run_rows(result) if rows is None else rows
    bins = spec.collision["bins"]
    out = []
    for robot in [*spec.robots, ALL] if len(spec.robots) > 1 else list(spec.robots):
        for task in spec.tasks:
            for name in detectors_of(spec):
                row = {"robot": robot, "task": task, "detector": name}
                hits = _select(rows, robot, task, name, "collision")
                rates = force_rates(hits, bins)
                row["collisions"] = len(hits)
                row["collision_rate"] = round(sum(r["detected"] for r in hits) / len(hits), 3) if hits else ""
                for (hit, of), lo, hi in zip(rates, bins[:-1], bins[1:]):
                    row[f"rate_{lo:g}-{hi:g}N"] = f"{hit}/{of}"
                edge = smallest_force(rates, bins)
                row["force_95_N"] = "" if edge is None else edge
                row.update(_delays(hits))
                for klass in ("missing-part", "wrong-payload", "misalignment"):
                    these = _select(rows, robot, task, name, klass)
                    row[klass] = f"{sum(r['detected'] for r in these)}/{len(these)}" if these else ""
                    row[f"{klass}_delay_median_ms"] = _delays(these)["delay_median_ms"] if these else ""
                nominal = _select(rows, robot, task, name, "nominal")
                hours = sum(r["duration_s"] for r in nominal) / 3600
                row["nominal_cycles"] = len(nominal)
                row["false_alarm_cycles"] = sum(r["alarm_cycle"] for r in nominal)
                row["false_alarms_per_hour"] = round(sum(r["alarms"] for r in nominal) / hours, 1) if hours else ""
                for key in ("pose_level", "timing_level"):
                    kind = key.split("_")[0]
                    for level in spec.variation[kind]:
                        at = [r for r in nominal if r[key] == level]
                        row[f"fa_{kind}_{level:g}"] = f"{sum(r['alarm_cycle'] for r in at)}/{len(at)}"
                        at_hours = sum(r["duration_s"] for r in at) / 3600
                        row[f"fa_per_hour_{kind}_{level:g}"] = \
                            round(sum(r["alarms"] for r in at) / at_hours, 1) if at_hours else ""
                of = sum(r["in_phase_of"] for r in nominal) if name in MATCHERS else 0
                for key in ("in_phase", "aligned"):
                    row[key] = round(sum(r[key] for r in nominal) / of, 3) if of else ""
                if spec.artefacts.active:
                    row.update(_artefact_summary(hits, nominal))
                out.append(row)
    return out


def _artefact_summary(hits: list[dict], nominal: list[dict]) -> dict:
    """A summary row's columns of the scored cycles with artefacts beside the same cycles without."""
    art_delays = _delays([{**r, "detected": r["art_detected"], "delay_samples": r["art_delay_samples"],
                           "delay_ms": r["art_delay_ms"]} for r in hits])
    by: dict = {}
    for r in nominal:
        for kind, channels in r["_by_artefact"].items():
            for channel, count in channels.items():
                by.setdefault(kind, {}).setdefault(channel, 0)
                by[kind][channel] += count
    hours = sum(r["art_duration_s"] for r in nominal) / 3600
    return {"false_alarm_samples": sum(r["alarm_samples"] for r in nominal),
            "art_collision_rate": round(sum(r["art_detected"] for r in hits) / len(hits), 3) if hits else "",
            "art_collisions_detected": sum(r["art_detected"] for r in hits),
            "collisions_detected": sum(r["detected"] for r in hits),
            **{f"art_{k}": v for k, v in art_delays.items()},
            "art_false_alarm_cycles": sum(r["art_alarm_cycle"] for r in nominal),
            "art_false_alarm_samples": sum(r["art_alarm_samples"] for r in nominal),
            "art_false_alarms_per_hour": round(sum(r["art_alarms"] for r in nominal) / hours, 1) if hours else "",
            "art_false_alarms_by_artefact": _by_artefact_text(by)}


def artefacts_markdown(result: dict, table: list[dict]) -> str:
    """The scored cycles without and with the spec's artefacts, side by side (the same cycles, the
    same thresholds): false-alarm cycles and samples, collisions detected and their delay, and the
    false-alarm samples with artefacts put down to each artefact, per channel."""
    spec = result["spec"]
    robot = ALL if len(spec.robots) > 1 else spec.robots[0]
    a = spec.artefacts
    on = [f"{a.glitches} glitch(es) of {a.glitch_size:g} x rated on the nominal at {a.glitch_at}" +
          (f" (joints {', '.join(map(str, a.glitch_joints))})" if a.glitch_joints else "")
          if a.glitches and a.glitch_size else "",
          f"start/stop transients {a.start_transient:g}/{a.stop_transient:g} x rated over {a.transient_time:g} s"
          if a.start_transient or a.stop_transient else "",
          f"friction drift {a.drift:g}/h ({a.drift_hours:g} h)" if a.drift else "",
          f"rate x{a.rate:g} from {a.rate_from:g} of the log in {a.rate_probability:g} of the logs"
          if a.rate != 1.0 and a.rate_probability else "",
          f"{a.drop:g} dropped" if a.drop else "", f"{a.duplicate:g} duplicated" if a.duplicate else "",
          f"{1000 * a.jitter:g} ms timestamp jitter" if a.jitter else ""]
    head = ["task", "detector", "FA cycles", "FA samples", "collisions detected", "delay med/worst ms",
            "FA samples with artefacts, by artefact: channel"]
    lines = ["Without -> with the artefacts (" + "; ".join(x for x in on if x) + "): the same scored cycles "
             "against the same thresholds (calibrated without artefacts). False alarms on the nominal cycles; "
             "each false-alarm sample put down to the artefact whose samples, or the matcher's window after "
             "them, hold it (elsewhere: no such artefact's; jitter and drift act everywhere).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def delay(r, prefix):
        return f"{r[prefix + 'delay_median_ms']}/{r[prefix + 'delay_worst_ms']}" if r[prefix + "delay_median_ms"] != "" \
            else "-"
    for r in (r for r in table if r["robot"] == robot):
        cells = [r["task"], r["detector"],
                 f"{r['false_alarm_cycles']}/{r['nominal_cycles']} -> {r['art_false_alarm_cycles']}/{r['nominal_cycles']}",
                 f"{r['false_alarm_samples']} -> {r['art_false_alarm_samples']}",
                 f"{r['collisions_detected']}/{r['collisions']} -> {r['art_collisions_detected']}/{r['collisions']}",
                 f"{delay(r, '')} -> {delay(r, 'art_')}", r["art_false_alarms_by_artefact"] or "-"]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def write_csv(path: os.PathLike | str, rows: list[dict]) -> Path:
    """rows as CSV, their keys the header (an empty file for no rows)."""
    path = Path(path)
    if not rows:
        path.write_text("")
        return path
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[k for k in rows[0] if not k.startswith("_")], extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def markdown(result: dict, table: list[dict] | None = None) -> str:
    """The all-robots summary (or the one robot's) as Markdown: detection, delay, false alarms and
    matching per task and detector; then false-alarm cycles against each variation level."""
    spec = result["spec"]
    table = summary(result) if table is None else table
    robot = ALL if len(spec.robots) > 1 else spec.robots[0]
    rows = [r for r in table if r["robot"] == robot]
    bins = spec.collision["bins"]
    bin_keys = [f"rate_{lo:g}-{hi:g}N" for lo, hi in zip(bins[:-1], bins[1:])]
    head = ["task", "detector", *[k[5:] for k in bin_keys], "F95 N", "delay med/worst ms (samples)", "missing part",
            "wrong payload", "misalign.", "FA cycles", "FA/h", "in phase / aligned"]
    lines = [f"Detection benchmark '{spec.name}' ({', '.join(spec.robots)}; seed {spec.seed}): collisions "
             "detected per force bin, the smallest force from which every bin is detected at >= 95 % (F95), "
             "delay of the detected collisions, other anomalies detected, false-alarm cycles among the scored "
             "nominal cycles and false alarms per hour, and for the matchers the share of samples (window inside a "
             "task phase, monitored joints, nominal cycles) whose matched section lies in a reference phase of the "
             "same kind, and lies there at the same point of the phase (aligned).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        delay = f"{r['delay_median_ms']}/{r['delay_worst_ms']} ({r['delay_median_samples']:g}/{r['delay_worst_samples']})" \
            if r["delay_median_ms"] != "" else "-"
        fa = f"{r['false_alarm_cycles']}/{r['nominal_cycles']}"
        cells = [r["task"], r["detector"], *[r[k] for k in bin_keys], r["force_95_N"] if r["force_95_N"] != "" else "-",
                 delay, r["missing-part"] or "-", r["wrong-payload"] or "-", r["misalignment"] or "-", fa,
                 r["false_alarms_per_hour"],
                 f"{100 * r['in_phase']:.0f} / {100 * r['aligned']:.0f} %" if r["in_phase"] != "" else "-"]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    levels = [f"fa_pose_{v:g}" for v in spec.variation["pose"]] + [f"fa_timing_{v:g}" for v in spec.variation["timing"]]
    lines += ["", "False-alarm cycles against the variation (pose: rad on every target joint; timing: speed "
              "override and dwell factor range, with pauses):", "",
              "| task | detector | " + " | ".join(k[3:].replace("_", " ") for k in levels) + " |",
              "|" + "---|" * (2 + len(levels))]
    for r in rows:
        lines.append(f"| {r['task']} | {r['detector']} | " + " | ".join(r[k] for k in levels) + " |")
    if spec.artefacts.active:
        lines += ["", artefacts_markdown(result, table).rstrip("\n")]
    return "\n".join(lines) + "\n"


def _fraction(text: str) -> float:
    hit, of = (int(x) for x in text.split("/"))
    return hit / of if of else math.nan


def _dodged(x: np.ndarray, i: int, count: int, log: bool) -> np.ndarray:
    """Series i's x positions moved sideways by its place among count series (a few per cent of a
    step between levels), so that series with equal values stand side by side, not on one another."""
    shift = (i - (count - 1) / 2) / max(count, 1)
    if log:
        return x * np.exp(0.35 * shift * np.log(x[1] / x[0])) if len(x) > 1 else x
    step = np.min(np.diff(x)) if len(x) > 1 else 1.0
    return x + 0.35 * shift * step


def _series(ax, x, y, i: int, count: int, label: str, log: bool = False) -> None:
    """One detector's line in a benchmark figure: its own colour, dash and hollow marker (series_style),
    the marker smaller for later series, so that a point under another still shows."""
    style = series_style(i)
    ax.plot(_dodged(np.asarray(x, float), i, count, log), y, color=style.color, ls=style.dash, marker=style.marker,
            mfc="none", mew=1.2, ms=8 - 3 * i / max(count - 1, 1), lw=1.2, alpha=0.9, label=label)


def plots(result: dict, out_dir: os.PathLike | str, table: list[dict] | None = None) -> list[Path]:
    """detection-vs-force.png and false-alarms-vs-variation.png, one panel per task; each detector
    has the same colour, dash and marker in every panel (up to 13 distinct: harness._palette), its
    points dodged sideways so that equal values stay visible, and one legend beside the panels."""
    from matplotlib.figure import Figure
    spec = result["spec"]
    table = summary(result) if table is None else table
    robot = ALL if len(spec.robots) > 1 else spec.robots[0]
    rows = [r for r in table if r["robot"] == robot]
    names = list(dict.fromkeys(r["detector"] for r in rows))
    bins = np.asarray(spec.collision["bins"], float)
    centers = 0.5 * (bins[:-1] + bins[1:])
    out_dir = Path(out_dir)
    paths = []
    fig = Figure(figsize=(4.2 * len(spec.tasks) + 1.8, 3.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(spec.tasks), sharey=True))
    for ax, task in zip(axes, spec.tasks):
        for r in (r for r in rows if r["task"] == task):
            rates = [_fraction(r[f"rate_{lo:g}-{hi:g}N"]) for lo, hi in zip(bins[:-1], bins[1:])]
            _series(ax, centers, rates, names.index(r["detector"]), len(names), r["detector"], log=True)
        ax.axhline(RATE_FOR_FORCE, color="0.6", lw=0.8, ls="--")
        ax.set(title=task, xlabel="collision force, N", xscale="log", xlim=(bins[0], bins[-1]), ylim=(-0.03, 1.03))
    axes[0].set_ylabel("detection rate")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right upper", fontsize=7, title="detector",
               title_fontsize=8)
    paths.append(out_dir / "detection-vs-force.png")
    fig.savefig(paths[-1], dpi=110)
    fig = Figure(figsize=(4.2 * len(spec.tasks) + 1.8, 6.4), layout="constrained")
    axes = np.atleast_2d(fig.subplots(2, len(spec.tasks), sharey=True)).reshape(2, len(spec.tasks))
    for col, task in enumerate(spec.tasks):
        for row_i, key in enumerate(("pose", "timing")):
            ax = axes[row_i, col]
            levels = spec.variation[key]
            for r in (r for r in rows if r["task"] == task):
                _series(ax, levels, [_fraction(r[f"fa_{key}_{v:g}"]) for v in levels], names.index(r["detector"]),
                        len(names), r["detector"])
            ax.set(title=task, xlabel=f"{key} variation level" + (", rad" if key == "pose" else ""),
                   ylim=(-0.03, 1.03))
        axes[0, col].set_ylabel("false-alarm cycles")
        axes[1, col].set_ylabel("false-alarm cycles")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside right upper", fontsize=7, title="detector",
               title_fontsize=8)
    paths.append(out_dir / "false-alarms-vs-variation.png")
    fig.savefig(paths[-1], dpi=110)
    return paths


def write_outputs(result: dict, out_dir: os.PathLike | str) -> dict:
    """runs.csv, summary.csv, summary.md, thresholds.csv and the figures in out_dir."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = run_rows(result)
    table = summary(result, rows)
    text = markdown(result, table)
    (out_dir / "summary.md").write_text(text)
    thresholds = []
    for (robot, task), per in result["thresholds"].items():
        n = len(result["references"][(robot, task)]["monitored"])
        for name, values in per.items():
            # the joints' thresholds, then the task force's channel (F) where the detector has one
            shown = ["off" if not np.isfinite(v) else f"{v:.6g}" for v in values]
            thresholds.append({"robot": robot, "task": task, "detector": name,
                               **{f"J{k + 1}": v for k, v in enumerate(shown[:n])}, "F": "".join(shown[n:])})
    return {"runs": write_csv(out_dir / "runs.csv", rows), "summary": write_csv(out_dir / "summary.csv", table),
            "thresholds": write_csv(out_dir / "thresholds.csv", thresholds), "markdown": out_dir / "summary.md",
            "figures": plots(result, out_dir, table), "text": text}
