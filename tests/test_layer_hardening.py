"""The FMI layer and the reference files against what a host's file system may hold: resources
deeper than PATH_MAX, FIFOs, directories and devices where a file is expected, and the messages
that name what is wrong."""
import math
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, sharedLibraryExtension
from fmpy import platform as fmpy_platform
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from harness.fmi.build import build_fmu
from harness.detect.reference import write_reference


def deep_folder(base: Path, length: int) -> Path:
    """A folder whose absolute path is longer than length (beyond PATH_MAX for length >= 4096):
    made one level at a time through directory descriptors, as no single path may be that long."""
    name = "d" * 200
    fd = os.open(base, os.O_RDONLY)
    path = str(base)
    try:
        while len(path) <= length:
            os.mkdir(name, dir_fd=fd)
            inner = os.open(name, os.O_RDONLY, dir_fd=fd)
            os.close(fd)
            fd = inner
            path += "/" + name
    finally:
        os.close(fd)
    return Path(path)


def open_deep(path: Path, flags=os.O_RDONLY, mode=0o644) -> int:
    """os.open for a path of any length: one directory at a time."""
    parts = path.parts
    fd = os.open(parts[0], os.O_RDONLY)
    for part in parts[1:-1]:
        inner = os.open(part, os.O_RDONLY, dir_fd=fd)
        os.close(fd)
        fd = inner
    try:
        return os.open(parts[-1], flags, mode, dir_fd=fd)
    finally:
        os.close(fd)


def extract_deep(fmu: Path, folder: Path) -> Path:
    """The FMU unzipped into a folder of any depth (zipfile itself takes the path whole)."""
    fd = open_deep(folder)
    cwd = os.getcwd()
    try:
        os.fchdir(fd)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall("fmu")
    finally:
        os.chdir(cwd)
        os.close(fd)
    return folder / "fmu"


def slave_at(unzipped: Path, fmu: Path, library_copy: Path, messages: list) -> FMU2Slave:
    """An instantiated FMU2Slave whose resources are in unzipped (of any length); its binary is
    loaded from a copy at a short path (dlopen takes no path beyond PATH_MAX)."""
    md = read_model_description(str(fmu))
    name = md.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as zf:
        library_copy.write_bytes(zf.read(f"binaries/{fmpy_platform}/{name}{sharedLibraryExtension}"))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=name, instanceName="deep",
                      libraryPath=str(library_copy))
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, n, status, cat, msg: messages.append(msg.decode()))
    slave._test_callbacks = callbacks
    slave.instantiate(callbacks=callbacks)
    return slave


def vr(fmu: Path, name: str) -> int:
    return next(v.valueReference for v in read_model_description(str(fmu)).modelVariables if v.name == name)


def reference_samples(n=30, seed=1):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(size=(n, 6)), axis=0) * 0.1, rng.normal(size=(n, 6))


@pytest.fixture
def packaged(tmp_path):
    q, dev = reference_samples()
    ref = write_reference(tmp_path / "reference.csv", q, dev)
    return build_fmu("KaMdtwDetector", tmp_path, filename="Packaged.fmu", resources={"reference.csv": ref},
                     start_values={"referenceFile": "reference.csv", "window": 7, "joint[3].threshold": 0.375})


def test_start_values_and_reference_under_a_path_beyond_path_max(tmp_path, packaged):
    folder = deep_folder(tmp_path, 4200)
    unzipped = extract_deep(packaged, folder)
    assert len(str(unzipped / "resources" / "startValues.txt")) > 4096
    messages = []
    slave = slave_at(unzipped, packaged, tmp_path / "lib.so", messages)
    try:
        assert slave.getInteger([vr(packaged, "window")]) == [7]
        assert slave.getReal([vr(packaged, "joint[3].threshold")]) == [0.375]
        slave.setString([vr(packaged, "referenceOutputFile")], [str(unzipped / "taught.csv")])
        slave.setupExperiment()
        slave.enterInitializationMode()
        slave.exitInitializationMode()          # referenceFile, relative to the deep resources/
        assert slave.getInteger([vr(packaged, "referenceLength")]) == [30]
        q, dev = reference_samples(12, seed=2)
        teach = vr(packaged, "teach")
        for s in range(12):                      # teach, and at its end write taught.csv beside resources/
            slave.setReal([vr(packaged, f"joint[{k + 1}].q") for k in range(6)], list(q[s]))
            slave.setReal([vr(packaged, f"joint[{k + 1}].tau") for k in range(6)], list(dev[s]))
            slave.setBoolean([teach], [s < 10])
            slave.doStep(s * 0.008, 0.008)
        slave.terminate()
    finally:
        slave.freeInstance()
    fd = open_deep(unzipped / "taught.csv")
    with os.fdopen(fd) as fh:
        assert fh.readline() == "# kamdtw reference: 10 samples, 6 joints\n"


def test_unreadable_start_values_are_an_error_not_skipped(tmp_path, packaged):
    """A startValues.txt that exists but cannot be read is an error naming it and the reason."""
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(packaged) as zf:
        zf.extractall(unzipped)
    (unzipped / "resources" / "startValues.txt").unlink()
    (unzipped / "resources" / "startValues.txt").mkdir()
    messages = []
    with pytest.raises(Exception, match="instantiate"):      # fmpy's own, for a failed fmi2Instantiate
        slave_at(unzipped, packaged, tmp_path / "lib.so", messages)
    assert any("startValues.txt" in m and "is a directory" in m for m in messages), messages


def test_a_very_long_path_in_a_message_keeps_the_reason(tmp_path):
    """A message about a file with a path of thousands of characters shows its start and end,
    and still says what is wrong."""
    from harness.fmi.driver import Fmu, FmuError
    long_missing = "/" + "/".join(["x" * 200] * 25) + "/reference.csv"
    with pytest.raises(FmuError) as info:
        Fmu(build_fmu("KaMdtwDetector", tmp_path), start_values={"referenceFile": long_missing})
    message = str(info.value)
    assert "cannot open reference file" in message and "reference.csv'" in message
    assert "No such file or directory" in message and len(message) < 600


def init_in_subprocess(fmu: Path, start_values: dict, timeout=60) -> str:
    """The FMU's initialization in a child process (so that a blocking open fails the test instead
    of hanging it); returns the error message, or 'initialized'."""
    import json
    import subprocess
    import sys
    script = ("import json, sys\nfrom harness.fmi.driver import Fmu, FmuError\n"
              "try:\n    Fmu(sys.argv[1], start_values=json.loads(sys.argv[2])).close()\n    print('initialized')\n"
              "except FmuError as exc:\n    print(exc)\n")
    try:
        result = subprocess.run([sys.executable, "-c", script, str(fmu), json.dumps(start_values)],
                                capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"initialization with {start_values} did not return within {timeout} s")
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


@pytest.fixture(scope="module")
def plain_detector(tmp_path_factory):
    return build_fmu("KaMdtwDetector", tmp_path_factory.mktemp("plain"))


def test_a_fifo_as_reference_file_is_refused_without_blocking(tmp_path, plain_detector):
    fifo = tmp_path / "reference.fifo"
    os.mkfifo(fifo)
    message = init_in_subprocess(plain_detector, {"referenceFile": str(fifo)})
    assert f"reference file '{fifo}'" in message and "is a FIFO (named pipe), not a regular file" in message


@pytest.mark.parametrize("kind,what", [("directory", "is a directory, not a regular file"),
                                       ("device", "is a device, not a regular file")])
def test_a_directory_or_device_as_reference_file_is_named_so(tmp_path, plain_detector, kind, what):
    path = tmp_path if kind == "directory" else Path("/dev/zero")
    message = init_in_subprocess(plain_detector, {"referenceFile": str(path)})
    assert f"reference file '{path}'" in message and what in message
    assert "larger than" not in message


def test_a_fifo_as_reference_output_is_refused_without_blocking(tmp_path, plain_detector):
    """Writing the taught reference into a FIFO nobody reads would block the step that ends teach."""
    import subprocess
    import sys
    fifo = tmp_path / "taught.fifo"
    os.mkfifo(fifo)
    script = ("import sys\nfrom harness.fmi.driver import Fmu, FmuError\n"
              "with Fmu(sys.argv[1], start_values={'referenceOutputFile': sys.argv[2], 'window': 2}) as fmu:\n"
              "    try:\n"
              "        for s in range(4):\n"
              "            fmu.set({'teach': s < 3, 'joint[1].q': 0.1 * s}); fmu.do_step(0.008)\n"
              "    except FmuError as exc:\n"
              "        print(exc)\n")
    try:
        result = subprocess.run([sys.executable, "-c", script, str(plain_detector), str(fifo)], capture_output=True,
                                text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("the end of teach blocked on a FIFO")
    assert result.returncode == 0, result.stderr
    assert f"cannot write reference file '{fifo}'" in result.stdout and "FIFO" in result.stdout


@pytest.mark.parametrize("fmu_name,name,value,message", [
    ("KaMdtwDetector", "referenceCapacity", 1000001, "referenceCapacity = 1000001 is outside [2, 1000000]"),
    ("KaMdtwDetector", "window", 1, "window = 1 is outside [2, 100000]"),
    ("KaMdtwDetector", "lever.min", math.nextafter(1e-12, 0), "lever.min = 9.999999999999998e-13 is below its minimum 1e-12"),
    ("RobotDynamics", "stepSize", math.nextafter(1e-6, 0), "stepSize = 9.999999999999997e-07 is below its minimum 1e-06"),
    ("RobotDynamics", "nJoints", 8, "nJoints = 8 is outside [1, 7]"),
])
def test_range_messages_tell_a_value_from_its_bound(tmp_path, fmu_name, name, value, message):
    """A value just beyond a bound is printed with the digits that tell it apart (the shortest that
    read back exactly), Integers as integers."""
    from harness.fmi.driver import Fmu, FmuError
    with pytest.raises(FmuError) as info:
        Fmu(build_fmu(fmu_name, tmp_path), start_values={name: value})
    assert message in str(info.value)


HEADER6 = "q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6"


@pytest.mark.parametrize("content,message", [
    ("q1,q2,q3,deviation1,deviation2,deviation3\n1,2,3,4,5,6\n",
     "line 1: the header is that of a reference of 3 joints (q1..q3,deviation1..deviation3), but nJoints = 6"),
    ("q1\n1\n", "line 1: header has 1 column, expected 12 for nJoints = 6 (q1..q6,deviation1..deviation6)"),
    ("# taught\n0.1,0.2,0.3,0.4,0.5,0.6,1,2,3,4,5,6\n",
     "line 2, column 1: header expected 'q1', found '0.1' (for nJoints = 6 the header is q1..q6,deviation1..deviation6; "
     "is the header line missing?)"),
    (HEADER6 + ",time\n", "line 1, column 13: header expected 'qd1', found 'time' (for nJoints = 6 the header is "
     "q1..q6,deviation1..deviation6, optionally followed by qd1..qd6,qdd1..qdd6)"),
    (HEADER6 + "," + ",".join(f"{kind}{k}" for kind in ("qd", "qdd") for k in range(1, 7)) + ",time\n",
     "line 1: header has 25 columns, more than the 24 for nJoints = 6 (q1..q6,deviation1..deviation6,qd1..qd6,"
     "qdd1..qdd6)"),
])
def test_reference_header_messages_say_what_was_expected(tmp_path, plain_detector, content, message):
    path = tmp_path / "ref.csv"
    path.write_text(content)
    assert message in init_in_subprocess(plain_detector, {"referenceFile": str(path)})


def with_resource(fmu: Path, out: Path, name: str, content: bytes | None) -> Path:
    """A copy of fmu at out whose resources/<name> holds content (None: without that file)."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            if item.filename != f"resources/{name}":
                zout.writestr(item, zin.read(item.filename))
        if content is not None:
            zout.writestr(f"resources/{name}", content)
    return out


@pytest.mark.parametrize("fmu_name", ["KaMdtwDetector", "RobotDynamics"])
@pytest.mark.parametrize("nul_at", [0, 4, -1])           # the first byte, inside a name, the last byte
def test_a_nul_byte_in_start_values_is_refused_not_looped_on(tmp_path, fmu_name, nul_at):
    """The line loop once stopped at a NUL without advancing: fmi2Instantiate never returned."""
    packaged = build_fmu(fmu_name, tmp_path, start_values={"nJoints": 5})
    with zipfile.ZipFile(packaged) as zf:
        text = bytearray(zf.read("resources/startValues.txt"))
    text[nul_at] = 0
    broken = with_resource(packaged, tmp_path / "Nul.fmu", "startValues.txt", bytes(text))
    message = init_in_subprocess(broken, {})
    assert "start values file '" in message and "startValues.txt' is not text (it contains a NUL byte)" in message


def test_start_values_lines_follow_the_text_files_rules(tmp_path):
    """Blank and comment lines are skipped, CRLF ends a line; a lone CR is refused, naming the line."""
    from harness.fmi.driver import Fmu
    packaged = build_fmu("KaMdtwDetector", tmp_path, start_values={"window": 7})
    good = with_resource(packaged, tmp_path / "Crlf.fmu", "startValues.txt",
                         b"# start values\r\n\r\n  \t\r\nwindow = 9\r\n  # indented comment\r\nnJoints = 4")
    with Fmu(good) as fmu:
        assert fmu.get(["window", "nJoints"]) == {"window": 9, "nJoints": 4}
    lone_cr = with_resource(packaged, tmp_path / "Cr.fmu", "startValues.txt", b"# start values\nwindow = 9\rnJoints = 4\n")
    message = init_in_subprocess(lone_cr, {})
    assert "startValues.txt line 2: a carriage return not followed by a line feed (lines end with LF or CRLF)" in message


def instantiate_with_location(fmu: Path, unzipped: Path, location: bytes | None, messages: list):
    """fmi2Instantiate of the FMU unzipped there, given fmuResourceLocation as it is (fmpy would make
    a file: URI of unzipped/resources); the slave, with .component None if it failed."""
    from ctypes import byref

    from fmpy.fmi2 import fmi2CoSimulation
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="where")
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, n, status, cat, msg: messages.append(msg.decode()))
    slave.callbacks = callbacks
    slave.component = slave.fmi2Instantiate(b"where", fmi2CoSimulation, md.guid.encode(), location, byref(callbacks),
                                            False, False)
    return slave


@pytest.fixture(params=["KaMdtwDetector", "RobotDynamics"])
def packaged_and_plain(request, tmp_path):
    """A packaged variant (start value nJoints = 5) and the plain FMU, each unzipped."""
    out = []
    for label, start in (("packaged", {"nJoints": 5}), ("plain", None)):
        fmu = build_fmu(request.param, tmp_path / label, start_values=start)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(tmp_path / label / "unzipped")
        out.append((fmu, tmp_path / label / "unzipped"))
    return out


def resources_uri(unzipped: Path) -> bytes:
    return (unzipped / "resources").as_uri().encode()


@pytest.mark.parametrize("location,why", [
    (None, "fmuResourceLocation is NULL"),
    (b"", "fmuResourceLocation is empty"),
    (b"http://example.com/fmu/resources", "fmuResourceLocation is a URI of another scheme than file:, not a local "
                                          "folder ('http://example.com/fmu/resources')"),
    (b"http:resources", "fmuResourceLocation is a URI of another scheme than file:"),
    (b"file://fileserver/fmu/resources", "fmuResourceLocation names another host (file://host/...), not a local folder"),
    (b"file:///tmp/a%00b", "fmuResourceLocation holds %00, a NUL byte no path can hold"),
])
def test_a_packaged_variant_without_a_local_resources_folder_is_an_error(packaged_and_plain, location, why):
    (packaged, unzipped), (plain, plain_unzipped) = packaged_and_plain
    messages = []
    slave = instantiate_with_location(packaged, unzipped, location, messages)
    assert slave.component is None
    guid = read_model_description(str(packaged)).guid
    assert len(messages) == 1 and f"is a packaged variant (GUID {guid}) whose start values and files are in its " \
                                  f"resources folder, but {why}" in messages[0], messages
    messages = []                                        # the plain FMU needs no resources: it works on
    slave = instantiate_with_location(plain, plain_unzipped, location, messages)
    assert slave.component is not None and messages == []
    slave.setupExperiment()
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.008)
    slave.terminate()
    slave.freeInstance()


@pytest.mark.parametrize("spoil", ["no folder", "empty folder", "no startValues.txt"])
def test_a_packaged_variant_whose_resources_are_gone_is_an_error_naming_what_is_missing(packaged_and_plain, spoil):
    (packaged, unzipped), _ = packaged_and_plain
    resources = unzipped / "resources"
    if spoil == "no startValues.txt":
        (resources / "startValues.txt").unlink()
    else:
        for path in resources.iterdir():
            path.unlink()
        if spoil == "no folder":
            resources.rmdir()
    messages = []
    slave = instantiate_with_location(packaged, unzipped, resources_uri(unzipped), messages)
    assert slave.component is None
    assert len(messages) == 1 and "is a packaged variant whose start values are in its resources folder, but cannot " \
        f"open start values file '{resources}/startValues.txt': No such file or directory" in messages[0], messages


@pytest.mark.parametrize("scheme", ["FILE", "File", "fIlE"])
def test_a_file_uri_in_any_case_finds_the_resources(packaged_and_plain, scheme):
    """URI schemes (and the host localhost) are case-insensitive (RFC 3986)."""
    (packaged, unzipped), _ = packaged_and_plain
    md = read_model_description(str(packaged))
    n_joints = next(v.valueReference for v in md.modelVariables if v.name == "nJoints")
    path = str(unzipped / "resources")
    for location in (f"{scheme}://{path}", f"{scheme}://LocalHost{path}", f"{scheme}:{path}"):
        messages = []
        slave = instantiate_with_location(packaged, unzipped, location.encode(), messages)
        assert slave.component is not None, messages
        assert slave.getInteger([n_joints]) == [5]           # its startValues.txt was applied
        slave.freeInstance()


def test_a_variant_with_resources_and_no_start_values_still_carries_start_values_txt(tmp_path):
    q, dev = reference_samples()
    fmu = build_fmu("KaMdtwDetector", tmp_path, resources={"cell.csv": write_reference(tmp_path / "c.csv", q, dev)})
    assert "+" in read_model_description(str(fmu)).guid
    with zipfile.ZipFile(fmu) as zf:
        assert zf.read("resources/startValues.txt").startswith(b"# start values of this packaged FMU")


def test_a_relative_reference_file_without_a_resources_folder_is_an_error(tmp_path, plain_detector):
    """Relative to the resources folder, as documented: not silently to the process's folder."""
    with zipfile.ZipFile(plain_detector) as zf:
        zf.extractall(tmp_path / "unzipped")
    messages = []
    slave = instantiate_with_location(plain_detector, tmp_path / "unzipped", b"http://example.com/r", messages)
    vr_ref = vr(plain_detector, "referenceFile")
    slave.setString([vr_ref], ["reference.csv"])
    slave.setupExperiment()
    slave.enterInitializationMode()
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    slave.freeInstance()
    assert messages[-1] == ("referenceFile 'reference.csv' is relative to the resources folder, but this instance has "
                            "none: fmuResourceLocation is a URI of another scheme than file:, not a local folder")
