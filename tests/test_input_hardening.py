"""Inputs that were taken without a word, or took the host down: recordings that are no text (a
byte order mark, a device, a FIFO, a sparse file, numbers only Python's float() reads), joint
angles outside the robot's limits (a log in degrees), references that every later step refuses,
and URDF arms longer than the FMUs take. Each is refused by name (file, line, column) before
anything is written, through the command as a user meets it, in a child process with a bounded
address space and a timeout where the old behaviour was to block or fill the memory."""
import math
import os
import re
import random
import textwrap

import numpy as np
import pytest

from bounded import GIB, kamdtw_bounded, run_bounded
from harness import cli
from harness.commission.logs import recording
from harness.commission.steps.identify_dh import measure_kinematically, read_tcp_recording, write_tcp_recording
from harness.commission.logs.recording import MAX_BYTES, MAX_LINE_BYTES, RecordingError, limits_fault, read_recording
from harness.commission.logs.recording_layout import read_log
from harness.commission.cell.scenario import ScenarioError, parse_scenario
from harness.fmi.text import NotADecimal, decimal, decimals
from harness.model.robots import MAX_JOINTS, example_robot_data_dir, load_robot, load_urdf
from test_decimal import NOT_FINITE, NOT_NUMBERS, bits, expected_parse, midpoints, random_doubles, random_texts

CELL = textwrap.dedent("""
    name = "from logs"
    [cell]
    robot = "vp6242"
    [detector]
    window = "0.32 s"
""")
N = 120
STEP = 0.008


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def motion(n=N):
    """A nominal log of the VP-6242 well within its limits: q (rad), measured and nominal torques."""
    t = STEP * np.arange(n)
    q = np.column_stack([0.3 * np.sin((k + 1) * t) for k in range(6)])
    tau = np.column_stack([np.cos((k + 1) * t) for k in range(6)])
    return t, q, tau, 0.98 * tau


def log_text(t, q, tau, nominal, cell=None) -> str:
    """Our CSV; cell(i, name, text) may replace the text of a cell."""
    names = ["time"] + [f"{b}{k + 1}" for b in ("q", "tau", "tauNominal") for k in range(q.shape[1])]
    lines = [",".join(names)]
    for i in range(len(t)):
        values = [repr(float(v)) for v in (t[i], *q[i], *tau[i], *nominal[i])]
        lines.append(",".join(cell(i, name, v) if cell else v for name, v in zip(names, values)))
    return "\n".join(lines) + "\n"


def write_log(path, *signals, cell=None):
    path.write_text(log_text(*(signals or motion()), cell=cell))
    return path


@pytest.fixture
def cell_file(tmp_path):
    path = tmp_path / "cell.toml"
    path.write_text(CELL)
    return path


def one_error_line(err: str, command: str) -> str:
    [line] = err.splitlines()
    assert line.startswith(f"kamdtw {command}: error: ")
    return line


# ------------------------------------------------------------------------------ numbers
def test_the_python_readers_number_syntax_is_the_fmus():
    """decimal() and decimals() against the oracle that fmu_src/common/decimal.c is tested on
    (tests/test_decimal.py): the same verdict for every text, the same double, bit for bit."""
    rng = random.Random(7)
    texts = ([repr(x) for x in random_doubles(rng, 2000)] + midpoints(rng, 300) + random_texts(rng, 3000)
             + NOT_NUMBERS + NOT_FINITE + ["1", "١", "１", "1\u00a0", "+.5", "5.", "0e999999999999999999"])
    for text in texts:
        status, want = expected_parse(text)
        if status == 1:
            with pytest.raises(NotADecimal):
                decimal(text)
            continue
        value = decimal(text)
        assert math.isfinite(value) == (status == 0), text
        if not math.isnan(value):
            assert bits(value) == want, text
    numbers = [t for t in texts if expected_parse(t)[0] == 0]
    assert [bits(v) for v in decimals(numbers)] == [bits(decimal(t)) for t in numbers]
    for bad in NOT_NUMBERS:                  # found at its place, however the column is read
        with pytest.raises(NotADecimal) as info:
            decimals(numbers[:50] + [bad] + numbers[50:60])
        assert info.value.index == 50


@pytest.mark.parametrize("text", ["1_0", "\uff11", "\u0663", "0x10", "1,5", "1d5"])
def test_a_number_only_python_reads_is_refused_in_every_recording_reader(tmp_path, text):
    """float() reads 1_0 as 10, and full-width and Arabic-Indic digits: not numbers to the FMUs."""
    def put(i, name, v):
        return text if (i, name) == (2, "q2") else v
    path = write_log(tmp_path / "log.csv", cell=put)
    if "," in text:       # a decimal comma is a field more
        with pytest.raises(RecordingError, match=r"log.csv' line 4: 20 values, expected 19"):
            read_log(path)
        return
    where = rf"log.csv' line 4, column 3 \(q2\): '{text}' is not a number"
    with pytest.raises(RecordingError, match=where + r" \(q\)"):
        read_log(path)
    with pytest.raises(RecordingError, match=where):
        read_recording(path)
    tcp = tmp_path / "tcp.csv"
    tcp.write_text(f"q1,q2,tcp_x,tcp_y,tcp_z\n0,0,0.1,0.2,0.3\n0,{text},0.1,0.2,0.3\n")
    with pytest.raises(RecordingError, match=rf"tcp.csv' line 3, column 2 \(q2\): '{text}' is not a number"):
        read_tcp_recording(tcp)


# ------------------------------------------------------------------------------ text
@pytest.mark.parametrize("bom", [True, False])
@pytest.mark.parametrize("end", [b"\n", b"\r\n", b"\r"])
def test_a_byte_order_mark_and_any_line_end_read_as_the_plain_file(tmp_path, bom, end):
    """Excel writes a UTF-8 byte order mark: it is skipped (it used to hide the 'time' column)."""
    plain = write_log(tmp_path / "plain.csv").read_bytes()
    path = tmp_path / "other.csv"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + plain.replace(b"\n", end))
    for read in (read_log, read_recording):
        a, b = read(tmp_path / "plain.csv"), read(path)
        for name in ("time", "q", "tau", "tau_nominal"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert list(read_log(path).lines) == list(range(2, N + 2))


def test_a_log_with_a_byte_order_mark_teaches(tmp_path, cell_file, capsys):
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbf" + write_log(tmp_path / "plain.csv").read_bytes())
    code, out, err = run(capsys, "teach", cell_file, "--recording", path, "--out", tmp_path / "cell")
    assert code == 0, err
    assert (tmp_path / "cell" / "reference.csv").is_file()


@pytest.mark.parametrize("content,message", [
    (b"time,q1\n0,0\n\xff\xfe,1\n", "is not text (line 3, byte 1 of the line is not UTF-8)"),
    (b"time,q1\n0,0\n1,\x001\n", "is not text (line 3 holds a NUL byte)"),
    ("time,q1\n0,0\n".encode("utf-16"), "is UTF-16 text: save it as UTF-8"),
    (b"0," * (MAX_LINE_BYTES // 2 + 10), f"line 1 is longer than {MAX_LINE_BYTES} bytes"),
])
def test_what_is_no_text_is_named_with_its_line(tmp_path, content, message):
    path = tmp_path / "log.csv"
    path.write_bytes(content)
    for read in (read_log, read_recording):
        with pytest.raises(RecordingError) as info:
            read(path)
        assert f"recording '{path}' {message}" in str(info.value)


def test_more_samples_than_the_limit_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(recording, "MAX_SAMPLES", N - 2)
    path = write_log(tmp_path / "log.csv")
    with pytest.raises(RecordingError, match=rf"log.csv' line {N}: more than {N - 2} samples \(the limit"):
        read_log(path)


READ = "import sys\nfrom harness.commission.logs.recording_layout import read_log\ntry:\n    read_log(sys.argv[1])\n" \
       "except ValueError as exc:\n    print(exc)\n"


@pytest.mark.parametrize("kind,message", [
    ("device", "cannot read recording '/dev/zero': it is a device, not a regular file"),
    ("fifo", "cannot read recording '{}': it is a FIFO (named pipe), not a regular file"),
    ("folder", "cannot read recording '{}': it is a directory, not a regular file"),
])
def test_no_regular_file_is_read(tmp_path, cell_file, kind, message):
    """/dev/zero was read until the memory ran out, a FIFO blocked the command forever."""
    path = {"device": "/dev/zero", "fifo": tmp_path / "pipe", "folder": tmp_path}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    done = run_bounded(READ, str(path), memory=GIB, timeout=60)
    assert done.stdout.strip() == message.format(path), done.stderr
    out = tmp_path / "out"
    done = kamdtw_bounded("teach", cell_file, "--recording", path, "--out", out, timeout=120)
    assert done.returncode == 1 and one_error_line(done.stderr, "teach") == f"kamdtw teach: error: {message.format(path)}"
    assert not out.exists()


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_a_reference_that_is_no_regular_file_is_named_as_such(tmp_path, kind):
    """monitor once said a FIFO given as --reference "does not exist"."""
    path = tmp_path / "pipe" if kind == "fifo" else tmp_path
    if kind == "fifo":
        os.mkfifo(path)
    what = "a FIFO (named pipe)" if kind == "fifo" else "a directory"
    done = kamdtw_bounded("monitor", "load-manipulation", "--reference", path, "--thresholds", tmp_path / "th.json",
                          "--out", tmp_path / "run", timeout=120)
    assert done.returncode == 1
    assert one_error_line(done.stderr, "monitor").endswith(f"cannot read reference file '{path}': it is {what}, "
                                                           "not a regular file")


def test_replay_names_a_device_too(tmp_path, cell_file):
    """replay first looks at a log's head for its layout: that read is bounded too."""
    from harness.detect.reference import write_reference
    reference = write_reference(tmp_path / "reference.csv", motion()[1], np.zeros((N, 6)))
    from harness.commission.steps.thresholds_file import file_sha256
    (tmp_path / "th.json").write_text(f'{{"thresholds": [1, 1, 1, 1, 1, 1], "reference_sha256": "{file_sha256(reference)}"}}')
    done = kamdtw_bounded("replay", "/dev/zero", cell_file, "--reference", reference, "--thresholds",
                          tmp_path / "th.json", "--out", tmp_path / "run", timeout=120)
    assert done.returncode == 1, done.stderr
    assert one_error_line(done.stderr, "replay").endswith("cannot read recording '/dev/zero': it is a device, "
                                                          "not a regular file")


def test_a_sparse_file_is_refused_at_its_first_line_and_a_larger_one_unread(tmp_path):
    """A 2 GB sparse file was read whole (4.4 GB) before a wrong message: now its first line's NUL
    bytes refuse it, in a child that may not take 1 GiB; one beyond MAX_BYTES is not opened."""
    sparse = tmp_path / "sparse.csv"
    with open(sparse, "wb") as fh:
        fh.truncate(2 * GIB)
    done = run_bounded(READ, str(sparse), memory=GIB, timeout=60)
    assert done.stdout.strip() == f"recording '{sparse}' is not text (line 1 holds a NUL byte)", done.stderr
    with open(sparse, "wb") as fh:
        fh.truncate(MAX_BYTES + 1)
    done = run_bounded(READ, str(sparse), memory=GIB, timeout=60)
    assert done.stdout.strip() == f"cannot read recording '{sparse}': it is larger than {MAX_BYTES} bytes", done.stderr


# ------------------------------------------------------------------------------ joint limits
def degrees_log(tmp_path):
    t, q, tau, nominal = motion()
    return write_log(tmp_path / "degrees.csv", t, np.degrees(q), tau, nominal), np.degrees(q)


def first_outside(q, robot):
    """(line, column) of our CSV's first q outside the robot's limits, sample by sample, joint by joint."""
    outside = (q < robot.lower) | (q > robot.upper)
    i, k = np.argwhere(outside)[0]
    return i + 2, k + 2


@pytest.mark.parametrize("command", ["teach", "calibrate", "replay"])
def test_a_log_in_degrees_is_refused_with_a_hint(tmp_path, cell_file, capsys, command):
    """Read as radians it gave thresholds about 25 times too high, and missed a collision."""
    path, q = degrees_log(tmp_path)
    line, column = first_outside(q, load_robot("vp6242"))
    from harness.detect.reference import write_reference
    reference = write_reference(tmp_path / "reference.csv", motion()[1], np.zeros((N, 6)))
    from harness.commission.steps.thresholds_file import file_sha256
    (tmp_path / "th.json").write_text(f'{{"thresholds": [1, 1, 1, 1, 1, 1], "reference_sha256": "{file_sha256(reference)}"}}')
    argv = {"teach": ["teach", cell_file, "--recording", path],
            "calibrate": ["calibrate", cell_file, "--reference", reference, "--recording", path, path],
            "replay": ["replay", path, cell_file, "--reference", reference, "--thresholds", tmp_path / "th.json"]}
    code, out, err = run(capsys, *argv[command], "--out", tmp_path / "out")
    assert code == 1 and out == ""
    line_text = one_error_line(err, command)
    assert f"recording '{path}' line {line}, column {column} (q{column - 1}): q of joint {column - 1} = " in line_text
    assert "is outside vp6242's limits" in line_text and "look like degrees" in line_text
    assert "[recording] table with q_scale = 0.0174532925" in line_text
    if command == "teach":
        assert not (tmp_path / "out").exists()


def test_the_log_in_degrees_with_q_scale_teaches_its_radians(tmp_path, capsys):
    path, _ = degrees_log(tmp_path)
    cell = tmp_path / "cell.toml"
    cell.write_text(CELL + f"[recording]\nq_scale = {math.pi / 180!r}\n")
    code, _, err = run(capsys, "teach", cell, "--recording", path, "--out", tmp_path / "cell")
    assert code == 0, err
    from harness.detect.reference import read_reference
    radians = motion()[1]           # as given: the default's median of three is the channels', not q's
    np.testing.assert_allclose(read_reference(tmp_path / "cell" / "reference.csv")[0], radians, rtol=1e-12)


def test_limits_fault_gives_no_degrees_hint_for_radians_just_beyond():
    robot = load_robot("vp6242")
    q = np.zeros((5, 6))
    q[3, 1] = robot.upper[1] + 0.1
    i, k, why = limits_fault(q, robot)
    assert (i, k) == (3, 1) and why.endswith(f"is outside vp6242's limits [{robot.lower[1]:.4g}, {robot.upper[1]:.4g}] (rad)")
    assert limits_fault(np.clip(q, robot.lower, robot.upper), robot) is None


def test_limits_a_dh_table_does_not_state_are_named_as_its_defaults():
    from harness.commission.cell.robot_table import RobotSpec, robot_from_spec
    chain = load_robot("vp6242").dh
    stated = robot_from_spec(RobotSpec(dh=chain, limits=((-4.0, 4.0),) * 6))
    unstated = robot_from_spec(RobotSpec(dh=chain))
    q = np.zeros((3, 6))
    q[1, 4] = 3.5
    assert limits_fault(q, stated) is None
    _, k, why = limits_fault(q, unstated)
    assert k == 4 and "the default of a DH table without limits" in why


def test_a_tcp_recording_in_degrees_is_refused(tmp_path, capsys):
    robot = load_robot("vp6242")
    moves = measure_kinematically(robot, samples=9)
    moves.q[:] = np.degrees(moves.q)
    path = write_tcp_recording(tmp_path / "moves.csv", moves)
    code, _, err = run(capsys, "identify-dh", "vp6242", "--recording", path, "--out", tmp_path / "robot.toml")
    assert code == 1
    line = one_error_line(err, "identify-dh")
    assert f"recording '{path}' line " in line and "look like degrees" in line
    assert not (tmp_path / "robot.toml").exists()


# ------------------------------------------------------------------------------ teach
def taught(tmp_path, capsys, cell, signals, out):
    path = write_log(tmp_path / "log.csv", *signals)
    return run(capsys, "teach", cell, "--recording", path, "--out", out), path


@pytest.mark.parametrize("case", ["deviation overflow", "deviation of 1e300", "q of 1e300"])
def test_teach_refuses_what_every_later_step_refuses_and_writes_nothing(tmp_path, capsys, case):
    """It wrote such references and exited 0 (calibrate, replay, monitor then refused them); an
    overflow gave an error naming no file and left an empty folder. Now teach names the recording's
    line, and leaves no folder, no file."""
    cell = tmp_path / "cell.toml"
    # the deviations as they are: the median of three would take a one-sample 1e300 out of the reference
    cell.write_text(CELL.replace('window = "0.32 s"', 'window = "0.32 s"\nlever_mode = "clamp"\ndeviation_filter = "none"'))
    t, q, tau, nominal = motion()
    if case == "deviation overflow":
        tau[50, 2], nominal[50, 2] = 1.7e308, -1.7e308
        expected = "line 52 (time 0.4): the deviation of joint 3, measured 1.7e+308 - nominal -1.7e+308, is not finite"
    elif case == "deviation of 1e300":
        tau[50, 2], nominal[50, 2] = 1e300, 0.0
        expected = "line 52 (time 0.4): the detector refuses this sample of a reference: joint[3].scaled = "
    else:
        q[50, 2] = 1e300
        expected = "line 52, column 4 (q3): q of joint 3 = 1e+300 is outside vp6242's limits"
    (code, out, err), path = taught(tmp_path, capsys, cell, (t, q, tau, nominal), tmp_path / "new" / "cell")
    assert code == 1 and out == ""
    assert f"recording '{path}' {expected}" in one_error_line(err, "teach")
    assert not (tmp_path / "new").exists()
    if case != "deviation overflow":        # the same samples as a reference: calibrate refuses sample 51
        from harness.detect.reference import write_reference
        reference = write_reference(tmp_path / "reference.csv", q, tau - nominal)
        t, q0, tau0, nominal0 = motion()
        runs = [write_log(tmp_path / "nominal1.csv"), write_log(tmp_path / "nominal2.csv", t, q0, tau0 + 0.01, nominal0)]
        code, _, err = run(capsys, "calibrate", cell, "--reference", reference, "--recording", *runs,
                           "--out", tmp_path / "calibrated")
        assert code == 1 and f"sample 51 of {N}: joint[" in one_error_line(err, "calibrate")


def test_a_failed_teach_leaves_the_old_reference_whole(tmp_path, capsys, cell_file):
    out = tmp_path / "cell"
    (code, _, err), _ = taught(tmp_path, capsys, cell_file, motion(), out)
    assert code == 0, err
    before = (out / "reference.csv").read_bytes()
    t, q, tau, nominal = motion()
    tau[10, 0], nominal[10, 0] = 1.7e308, -1.7e308
    (code, _, err), _ = taught(tmp_path, capsys, cell_file, (t, q, tau, nominal), out)
    assert code == 1 and "is not finite" in err
    assert (out / "reference.csv").read_bytes() == before and sorted(os.listdir(out)) == ["reference.csv"]


# ------------------------------------------------------------------------------ URDF arms
def chain_urdf(path, n, fixed_tip=False):
    """A URDF of n revolute joints in a chain (links l0..ln), and a fixed tool link if fixed_tip."""
    out = ['<?xml version="1.0"?>', '<robot name="long">', '<link name="l0"/>']
    for k in range(1, n + 1):
        out.append(f'<link name="l{k}"><inertial><mass value="1"/><origin xyz="0 0 0.05"/><inertia ixx="0.01" '
                   'ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')
        out.append(f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
                   f'<origin xyz="0 0 0.1"/><axis xyz="{"0 0 1" if k % 2 else "0 1 0"}"/>'
                   '<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>')
    if fixed_tip:
        out += ['<link name="tool"/>', f'<joint name="mount" type="fixed"><parent link="l{n}"/><child link="tool"/>'
                '</joint>']
    path.write_text("\n".join(out + ["</robot>"]))
    return path


def test_a_urdf_arm_of_more_joints_than_the_fmus_take_is_refused_naming_the_file(tmp_path, capsys):
    assert load_urdf(chain_urdf(tmp_path / "seven.urdf", MAX_JOINTS)).n_joints == MAX_JOINTS
    path = chain_urdf(tmp_path / "eight.urdf", MAX_JOINTS + 1, fixed_tip=True)
    for tcp in (None, "tool", f"j{MAX_JOINTS + 1}"):
        with pytest.raises(ValueError, match=rf"URDF '{path}': the chain from the base to '(tool|l8|j8)' has "
                                             rf"{MAX_JOINTS + 1} moving joints \(j1, j2, .*j8\); the FMUs take arms of "
                                             rf"1..{MAX_JOINTS} joints"):
            load_urdf(path, tcp)
    assert load_urdf(path, "l7").n_joints == 7            # a shorter chain of the same tree is an arm
    with pytest.raises(ValueError, match="to 'l0' has no moving joint"):
        load_urdf(path, "l0")
    cell = tmp_path / "cell.toml"
    cell.write_text(CELL.replace('robot = "vp6242"', 'robot = "eight.urdf"'))
    code, _, err = run(capsys, "teach", cell, "--recording", write_log(tmp_path / "log.csv"), "--out", tmp_path / "o")
    assert code == 1
    assert one_error_line(err, "teach") == (f"kamdtw teach: error: {cell} line 4: [cell].robot: URDF '{path}': the chain "
                                            "from the base to 'tool' has 8 moving joints (j1, j2, j3, j4, j5, j6, j7, "
                                            "j8); the FMUs take arms of 1..7 joints")


@pytest.mark.parametrize("old, new, message", [
    ('<mass value="1"/>', '<mass value="nan"/>', "link 'l2': <mass value=\"nan\"> is not a finite number"),
    ('<mass value="1"/>', '<mass value="-1"/>', "link 'l2': <mass value=\"-1\"> is negative"),
    ('ixx="0.01"', 'ixx="-0.01"', "link 'l2': <inertia ixx=\"-0.01\"> is negative"),
    ('<origin xyz="0 0 0.1"/>', '<origin xyz="0 nan 0.1"/>', "joint 'j2': <origin xyz=\"0 nan 0.1\"> is not a finite"),
    ('effort="10"', 'effort="inf"', "joint 'j2': <limit effort=\"inf\"> is not a finite number"),
])
def test_a_urdf_number_that_no_arm_has_is_refused_naming_its_link_or_joint(tmp_path, old, new, message):
    """urdfdom dropped an <inertial> of mass "nan" or -1 without a word: the link weighed nothing."""
    path = chain_urdf(tmp_path / "arm.urdf", 3)
    lines = path.read_text().splitlines()
    index = next(i for i, line in enumerate(lines) if ('name="l2"' in line or 'name="j2"' in line) and old in line)
    lines[index] = lines[index].replace(old, new, 1)
    path.write_text("\n".join(lines))
    with pytest.raises(ValueError, match=re.escape(f"URDF '{path}': {message}")):
        load_urdf(path)


def test_the_pandas_tree_of_nine_moving_joints_is_an_arm_of_seven():
    """Its fingers are on chains of 8 moving joints; its default TCP frame (panda_hand_tcp) on one of 7."""
    try:
        path = example_robot_data_dir() / "panda_description/urdf/panda.urdf"
    except FileNotFoundError as exc:
        pytest.skip(str(exc))
    assert load_urdf(path).n_joints == 7
    with pytest.raises(ValueError, match="to 'panda_leftfinger' has 8 moving joints"):
        load_urdf(path, "panda_leftfinger")


def test_a_chain_of_a_hundred_thousand_joints_is_refused_before_pinocchio_reads_it(tmp_path):
    """1000 joints were killed by the kernel's out-of-memory killer (and took the machine's memory);
    pinocchio's parser itself crashes on some thousands. In a child that may not take 1.5 GiB."""
    path = chain_urdf(tmp_path / "long.urdf", 100_000)
    done = kamdtw_bounded("identify-dh", path, "--out", tmp_path / "robot.toml", memory=3 * GIB // 2, timeout=300)
    assert done.returncode == 1, done.stderr
    assert one_error_line(done.stderr, "identify-dh") == (
        f"kamdtw identify-dh: error: URDF '{path}': more than 1000 joints from the base to link 'l1001' (the FMUs "
        "take arms of 1..7 joints)")
    path = chain_urdf(tmp_path / "thousand.urdf", 1000)
    done = kamdtw_bounded("identify-dh", path, "--out", tmp_path / "robot.toml", memory=3 * GIB // 2, timeout=300)
    assert done.returncode == 1 and "has 1000 moving joints (j1, j2, j3, ..., j1000)" in done.stderr, done.stderr


def test_a_dh_table_of_more_joints_than_the_fmus_take_is_refused():
    rows = ", ".join(["0.1"] * (MAX_JOINTS + 1))
    with pytest.raises(ScenarioError, match=rf"cell.toml line 3: \[robot\].dh.a: {MAX_JOINTS + 1} link lengths: the "
                                            rf"FMUs take arms of 1..{MAX_JOINTS} joints"):
        parse_scenario(f'name = "x"\n[robot]\ndh = {{ a = [{rows}], alpha = [{rows}], d = [{rows}] }}\n', "cell.toml")
