"""The kamdtw command never answers bad input with a traceback: one `kamdtw CMD: error:` line and
exit 1 (usage errors: argparse's exit 2), nothing half-written left behind; the FMUs' warnings are
shown; --version, --quiet, --verbose; progress bars drawn by tqdm."""
import os
import re

import pytest

import harness
from harness import cli
from harness.commission.cell import cell_fmus as cell_module
from harness.fmi.driver import LogMessage
from test_workflow import SMALL, cell  # noqa: F401  (the taught and calibrated small cell)


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


@pytest.fixture
def files(cell, tmp_path):       # noqa: F811
    scenario = tmp_path / "small.toml"
    scenario.write_text(SMALL)
    _, reference, _, out, _ = cell
    return scenario, reference, out / "thresholds.json"


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"kamdtw {harness.__version__}"


@pytest.mark.parametrize("change,message", [
    (lambda t: "anomaly = [1, 2]\n" + t.split("[[anomaly]]")[0], "line 1: anomaly: must be an array of tables"),
    (lambda t: t.replace("[detector]", "move_time = 1e7\n[detector]"), "[task].move_time: 10000000.0 is out of range"),
    (lambda t: t.replace("noise = 0.05", "noise = 0.05\nseed = 4294967297"), "[cell].seed: 4294967297 is out of"),
    (lambda t: t.replace("places = [[0.9,", "places = [[nan,"), "[task].places: entry 1 must be a list of 6 finite"),
    (lambda t: t.replace("window = 40", 'window = "1e-9 s"'), "[detector].window: '1e-9 s' is 0 samples at the cell's "
                                                             "step of 0.008 s: the detector's window is 2 to 100000"),
])
def test_bad_scenarios_are_one_error_line_and_exit_1(tmp_path, capsys, change, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(change(SMALL))
    code, out, err = run(capsys, "teach", bad, "--out", tmp_path / "cell")
    assert code == 1 and out == ""
    assert err.startswith(f"kamdtw teach: error: {bad} line ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "cell").exists()


BAD_FILES = [
    ("reference", "q1,deviation1\n0.1,0.2\n", "reference file '{}' line 1: the header is that of a reference of 1 joint"),
    ("reference", "q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6\n",
     "reference file '{}' has 0 samples"),
    ("thresholds", '{"thresholds": [1.0, 2.0]}', "thresholds file '{}': 2 thresholds, the robot has 6 joints"),
    ("thresholds", '{"thresholds": 5}', "thresholds file '{}': 'thresholds' must be a flat list"),
    ("scenario", b"\xd6\x00\xff", "scenario '{}' cannot be read: 'utf-8' codec can't decode"),
    ("recording", b"\xd6\x00\xff", "recording '{}' is not text"),
]
READS = {"calibrate": ("scenario", "reference"), "monitor": ("scenario", "reference", "thresholds"),
         "replay": ("scenario", "reference", "thresholds", "recording"),
         "package": ("scenario", "reference", "thresholds")}


@pytest.mark.parametrize("command,bad,content,message", [(c, *case) for c, reads in READS.items()
                                                         for case in BAD_FILES if case[0] in reads])
def test_bad_input_files_are_named_before_anything_runs(files, tmp_path, capsys, command, bad, content, message):
    scenario, reference, thresholds = files
    given = {"scenario": scenario, "reference": reference, "thresholds": thresholds,
             "recording": tmp_path / "recording.csv"}
    given[bad] = tmp_path / f"bad-{bad}"
    given[bad].write_bytes(content if isinstance(content, bytes) else content.encode())
    argv = [command] + ([given["recording"]] if command == "replay" else []) + \
        [given["scenario"], "--reference", given["reference"], "--out", tmp_path / "out"] + \
        ([] if command == "calibrate" else ["--thresholds", given["thresholds"]])
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert err.startswith(f"kamdtw {command}: error: ") and message.format(given[bad]) in err and err.count("\n") == 1


@pytest.mark.parametrize("command", ["package", "export-ssp"])
@pytest.mark.parametrize("where,message", [
    ("folder", "it is a folder (give the name of the file to write)"),
    ("under a file", "is a file, not a folder"),
    ("too long", "File name too long"),
    ("unwritable", "Permission denied"),
])
def test_writing_where_one_cannot_is_an_error_naming_the_path(files, tmp_path, capsys, monkeypatch, command, where,
                                                              message):
    scenario, reference, thresholds = files
    target = tmp_path / "out"
    target.mkdir()
    (target / "a file").write_text("keep me")
    out = {"folder": target, "under a file": target / "a file" / "x.fmu", "too long": target / ("y" * 300 + ".fmu"),
           "unwritable": target / "x.fmu"}[where]
    if where == "unwritable":          # as root nothing is unwritable: the folder refuses renames instead
        def refuse(src, dst):
            raise PermissionError(13, "Permission denied", os.fspath(src), None, os.fspath(dst))
        monkeypatch.setattr(os, "replace", refuse)
    code, stdout, err = run(capsys, command, scenario, "--reference", reference, "--thresholds", thresholds,
                            "--out", out)
    assert code == 1 and stdout == ""
    assert err == f"kamdtw {command}: error: cannot write '{out}': {message}\n" or \
        (where == "under a file" and f"cannot write '{out}': '{target / 'a file'}' {message}" in err)
    assert sorted(os.listdir(target)) == ["a file"]              # no *.fmu.part, no .NAME-fmus/ left
    assert (target / "a file").read_text() == "keep me"


def _another_reference(reference, folder):
    """A reference of the same cell taught again: the same samples with other deviations."""
    from harness.detect.reference import read_reference, write_reference
    q, deviation = read_reference(reference)
    return write_reference(folder / "reference.csv", q, 1.01 * deviation)


@pytest.mark.parametrize("command", ["monitor", "replay", "package", "export-ssp"])
def test_thresholds_calibrated_on_another_reference_are_refused_naming_both(files, tmp_path, capsys, command):
    scenario, reference, thresholds = files
    other = _another_reference(reference, tmp_path)
    argv = [command] + ([tmp_path / "run.csv"] if command == "replay" else []) + \
        [scenario, "--reference", other, "--thresholds", thresholds, "--out", tmp_path / "out"]
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert err.startswith(f"kamdtw {command}: error: thresholds file '{thresholds}' was calibrated on another "
                          f"reference ('{reference}') than '{other}': its reference_sha256 is ") and err.count("\n") == 1
    assert "calibrate again on this reference" in err and not (tmp_path / "out").exists()


def test_the_python_api_refuses_a_calibration_of_another_reference(cell, tmp_path):   # noqa: F811
    from harness.commission.steps.export import package
    from harness.commission.steps.pipeline import monitor
    scenario, reference, _, _, calibration = cell
    other = _another_reference(reference, tmp_path)
    for write in (lambda: package(scenario, other, calibration, tmp_path / "x.fmu"),
                  lambda: monitor(scenario, other, calibration, tmp_path / "run")):
        with pytest.raises(ValueError, match="the calibration was calibrated on another reference"):
            write()
    assert os.listdir(tmp_path) == ["reference.csv"]


def test_thresholds_that_name_no_reference_hash_are_warned_of_and_used(files, tmp_path, capsys):
    import json
    scenario, reference, thresholds = files
    older = tmp_path / "thresholds.json"            # as calibrate wrote it before it recorded the hash
    older.write_text(json.dumps({k: v for k, v in json.loads(thresholds.read_text()).items() if k != "reference_sha256"}))
    code, out, err = run(capsys, "package", scenario, "--reference", reference, "--thresholds", older,
                         "--out", tmp_path / "x.fmu")
    assert code == 0 and out == f"{tmp_path / 'x.fmu'}\n"
    assert err == (f"kamdtw package: warning: thresholds file '{older}' does not record the reference it was "
                   f"calibrated on (no reference_sha256: an older calibrate); it is taken to belong with '{reference}': "
                   "calibrate again to be sure\n")


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("command", ["monitor", "replay"])
def test_a_run_stopped_after_its_recording_leaves_the_previous_run_folder_as_it_was(files, tmp_path, capsys,
                                                                                    monkeypatch, command):
    from pathlib import Path
    from harness.commission.reports import report
    scenario, reference, thresholds = files
    other_seed = tmp_path / "seed7.toml"            # another run of the cell: another recording
    other_seed.write_text(SMALL.replace("noise = 0.05", "noise = 0.05\nseed = 7"))
    for cell_file, out in ((scenario, "monitored"), (other_seed, "monitored7")):
        code, _, err = run(capsys, "-q", "monitor", cell_file, "--reference", reference, "--thresholds", thresholds,
                           "--out", tmp_path / out)
        assert code == 0, err

    def argv(which):            # the first run, or the other one
        cell_file, monitored = (scenario, "monitored") if which == 0 else (other_seed, "monitored7")
        return [command] + ([tmp_path / monitored / "recording.csv"] if command == "replay" else []) + \
            [cell_file, "--reference", reference, "--thresholds", thresholds, "--out", tmp_path / "run", "-q"]
    code, _, err = run(capsys, *argv(0))
    assert code == 0, err
    before = _snapshot(tmp_path / "run")
    assert {"recording.csv", "summary.txt", "report.html", "cost.png"} <= set(before)
    written = []

    def killed(out_dir, *args, **kwargs):            # the recording written, the report not
        written.append((Path(out_dir) / "recording.csv").read_bytes())
        raise KeyboardInterrupt
    monkeypatch.setattr(report, "write_report", killed)
    code, _, err = run(capsys, *argv(1))
    assert code == 130 and err == f"kamdtw {command}: interrupted\n"
    assert written[0] != before["recording.csv"]             # the new run's, not yet in place
    assert _snapshot(tmp_path / "run") == before
    assert sorted(os.listdir(tmp_path)) == ["monitored", "monitored7", "run", "seed7.toml", "small.toml"]   # no temporary


@pytest.mark.parametrize("command", ["monitor", "replay"])
def test_a_run_is_not_written_over_a_folder_of_other_files(files, tmp_path, capsys, command):
    scenario, reference, thresholds = files
    folder = tmp_path / "cell"
    folder.mkdir()
    for name in ("reference.csv", "thresholds.json"):
        (folder / name).write_bytes((reference.parent / name).read_bytes())
    before = _snapshot(folder)
    argv = [command] + ([tmp_path / "run.csv"] if command == "replay" else []) + \
        [scenario, "--reference", folder / "reference.csv", "--thresholds", folder / "thresholds.json", "--out", folder]
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert err == (f"kamdtw {command}: error: cannot write the run into '{folder}': it holds files a run does not write "
                   "(reference.csv, thresholds.json), and a run replaces its folder whole: give the run a folder of its "
                   f"own, e.g. '{folder / 'run1'}'\n")
    assert _snapshot(folder) == before


def test_export_ssp_writes_either_flavour(files, tmp_path, capsys):
    import zipfile
    scenario, reference, thresholds = files
    for flavour in ("fmpy", "libcosim"):
        out = tmp_path / f"{flavour}.ssp"
        code, stdout, err = run(capsys, "export-ssp", scenario, "--reference", reference, "--thresholds", thresholds,
                                "--out", out, "--flavour", flavour, "-q")
        assert code == 0 and stdout == f"{out}\n" and err == ""
        ssd = zipfile.ZipFile(out).read("SystemStructure.ssd").decode()
        assert ('startElement="detector" startConnector="alarm" endConnector="alarm"' in ssd) == (flavour == "fmpy")
    assert sorted(os.listdir(tmp_path)) == ["fmpy.ssp", "libcosim.ssp", "small.toml"]


def test_usage_errors_exit_2(capsys, tmp_path):
    for argv in (["teach"], ["teach", "x.toml", "--bogus"], ["demo", "--seed", "4294967297"],
                 ["-q", "-v", "build"], ["bench", "robot", "--repeats", "0"],
                 ["export-ssp", "x", "--reference", "r", "--thresholds", "t", "--flavour", "x"]):
        with pytest.raises(SystemExit) as info:
            cli.main(argv)
        assert info.value.code == 2, argv
        assert "usage: kamdtw" in capsys.readouterr().err


def test_teach_that_cannot_write_its_reference_fails(files, tmp_path, capsys):
    scenario, _, _ = files
    (tmp_path / "cell" / "reference.csv").mkdir(parents=True)
    code, out, err = run(capsys, "teach", scenario, "--out", tmp_path / "cell")
    assert code == 1 and "reference:" not in out
    assert re.search(r"kamdtw teach: error: detector: at fmi2Terminate: the taught reference \(\d+ samples\) was not "
                     f"stored: cannot write reference file '{re.escape(str(tmp_path / 'cell' / 'reference.csv'))}': "
                     "it is a directory, not a regular file\n$", err), err


def test_the_fmus_warnings_are_shown_once_each(tmp_path, capsys):
    long_window = tmp_path / "window.toml"
    long_window.write_text(SMALL.replace("window = 40", "window = 2000"))
    code, out, err = run(capsys, "teach", long_window, "--out", tmp_path)
    lines = out.splitlines()        # the reference, then the load cell's payload, identified and stated
    assert code == 0 and lines[0] == f"reference: {tmp_path / 'reference.csv'}"
    assert [line.split(":")[0] for line in lines[1:]] == ["payload identified", "payload stated"]
    assert err == ("kamdtw teach: warning: detector: the taught reference has 600 samples, fewer than window = 2000: "
                   "the matches span less than the reference phases the window holds\n")
    code, out, err = run(capsys, "--quiet", "teach", long_window, "--out", tmp_path)
    assert code == 0 and out == f"reference: {tmp_path / 'reference.csv'}\n" and err == ""


def test_repeated_warnings_are_one_line_with_their_count(capsys):
    rejected = [LogMessage("Warning", "logStatusWarning", f"t = {t}: joint[2].q is not finite; sample rejected "
                           f"({k + 1} so far)", "detector") for k, t in enumerate((0.008, 0.016, 1.5e-2))]
    joint3 = LogMessage("Warning", "logStatusWarning", "t = 0.5: joint[3].q is not finite; sample rejected (4 so far)",
                        "detector")
    other = LogMessage("Warning", "logStatusWarning", "matcher = 3: not available ## here", "detector")
    cli._show_warnings("replay", rejected + [joint3, other, LogMessage("OK", "logEvents", "teach started", "detector")])
    assert capsys.readouterr().err == (
        "kamdtw replay: warning: detector: t = 0.008: joint[2].q is not finite; sample rejected (1 so far) [3 times]\n"
        "kamdtw replay: warning: detector: t = 0.5: joint[3].q is not finite; sample rejected (4 so far)\n"
        "kamdtw replay: warning: detector: matcher = 3: not available # here\n")


def test_library_warnings_are_one_line_and_none_with_quiet(capsys, monkeypatch, tmp_path):
    """A numpy warning (a degenerate computation the harness does not foresee) is one `warning:` line
    naming where it came from; --quiet shows none of them (it once showed Python's two-line form),
    but still the error."""
    import numpy as np

    def degenerate(args):
        np.divide(np.ones(2), np.zeros(2))
        if args.out == "fail":
            raise ValueError("the result is degenerate")
        return 0
    monkeypatch.setattr(cli, "_cmd_build", degenerate)
    code, out, err = run(capsys, "build", "--out", tmp_path)
    assert code == 0 and re.fullmatch(r"kamdtw build: warning: RuntimeWarning: divide by zero encountered in divide "
                                      r"\(test_cli.py:\d+\)\n", err)
    code, out, err = run(capsys, "-q", "build", "--out", tmp_path)
    assert code == 0 and err == ""
    code, out, err = run(capsys, "-q", "build", "--out", "fail")
    assert code == 1 and err == "kamdtw build: error: the result is degenerate\n"


def test_quiet_prints_only_the_result_lines_and_verbose_every_message(files, tmp_path, capsys):
    scenario, reference, thresholds = files
    code, out, err = run(capsys, "monitor", scenario, "--reference", reference, "--thresholds", thresholds,
                         "--out", tmp_path / "run", "-q")
    assert code == 0 and out == f"report: {tmp_path / 'run' / 'report.html'}\n" and err == ""
    code, out, err = run(capsys, "monitor", scenario, "--reference", reference, "--thresholds", thresholds,
                         "--out", tmp_path / "run")
    assert code == 0 and out.endswith(f"report: {tmp_path / 'run' / 'report.html'}\n") and len(out.splitlines()) > 2
    code, out, err = run(capsys, "--verbose", "teach", scenario, "--out", tmp_path / "cell")
    assert code == 0 and "kamdtw teach: OK [logEvents] detector: t = 0: teach started (new reference)" in err
    assert "kamdtw teach: OK [logEvents] detector: teach ended: reference frozen with 600 samples" in err


def test_internal_errors_and_interrupts(capsys, monkeypatch, tmp_path):
    def broken(args):
        raise TypeError("a bug")
    monkeypatch.setattr(cli, "_cmd_build", broken)
    code, out, err = run(capsys, "build", "--out", tmp_path)
    assert code == 1 and err == ("kamdtw build: error: internal error: TypeError: a bug (run with --verbose for the "
                                 "traceback)\n")
    assert cli.main(["build", "--out", str(tmp_path), "--verbose"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and err.endswith("kamdtw build: error: internal error: TypeError: a bug\n")

    def singular(args):     # numpy's own words are no input error: a check the harness lacks
        import numpy as np
        np.linalg.inv(np.zeros((2, 2)))
    monkeypatch.setattr(cli, "_cmd_build", singular)
    code, out, err = run(capsys, "build", "--out", tmp_path)
    assert code == 1 and err == ("kamdtw build: error: internal error: LinAlgError: Singular matrix (run with --verbose "
                                 "for the traceback)\n")

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "_cmd_build", interrupted)
    code, out, err = run(capsys, "build", "--out", tmp_path)
    assert code == 130 and err == "kamdtw build: interrupted\n"


def test_progress_bars_are_tqdms_and_off_when_quiet(capsys, monkeypatch):
    monkeypatch.setattr(cell_module, "progress_bars", True)
    show = cell_module._progress("calibrate 1/3")
    for done in (1, 50, 100):
        show(done, 100)
    err = capsys.readouterr().err
    assert re.search(r"calibrate 1/3: +100%\|.*\| 100/100", err)
    monkeypatch.setattr(cell_module, "progress_bars", False)
    show = cell_module._progress("teach")
    show(100, 100)
    assert capsys.readouterr().err == ""
