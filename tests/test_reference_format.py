"""The reference file format (defined at the top of fmu_src/kamdtw/reference_csv.h) as the FMU's C
parser and harness/reference.py read it: the same tricky files get the same verdict, the same
message (line and column) when refused, and the same values, bit for bit, when accepted."""
import os
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from harness.detect.reference import ReferenceFormatError, read_reference, read_reference_samples

HERE = Path(__file__).parent
SRC = HERE.parent / "fmu_src"
H = b"q1,q2,deviation1,deviation2"
M = H + b",qd1,qd2,qdd1,qdd2"           # with the optional qd, qdd

FILES = {
    "lf": H + b"\n1,2,3,4\n5,6,7,8\n",
    "crlf": H + b"\r\n1,2,3,4\r\n5,6,7,8\r\n",
    "lf and crlf mixed": H + b"\r\n1,2,3,4\n5,6,7,8\r\n",
    "no final line end": H + b"\n1,2,3,4",
    "cr only": H + b"\r1,2,3,4\r5,6,7,8\r",
    "stray cr in a row": H + b"\n1,2\r,3,4\n",
    "cr at the very end": H + b"\n1,2,3,4\r",
    "cr in a comment": b"# made on a Mac\r" + H + b"\n1,2,3,4\n",
    "hex float": H + b"\n0x1p3,2,3,4\n",
    "hex integer": H + b"\n0x10,2,3,4\n",
    "digit separator": H + b"\n1_0,2,3,4\n",
    "decimal comma": H + b"\n1,5,2,3,4\n",
    "inf": H + b"\n1,inf,3,4\n",
    "nan": H + b"\n1,2,NaN,4\n",
    "signed infinity": H + b"\n1,2,3,-Infinity\n",
    "overflow": H + b"\n1e999,2,3,4\n",
    "just beyond the largest double": H + b"\n1.7976931348623159e308,2,3,4\n",
    "the largest double": H + b"\n1.7976931348623157e308,-2.2250738585072014e-308,5e-324,-0\n",
    "underflow to zero": H + b"\n1e-999,2,3,4\n",
    "number forms": H + b"\n+1,.5,5.,1.e3\n-0.0,00012,1E+2,-2.32e-20\n",
    "many digits and a tie": H + b"\n9007199254740993,0.1000000000000000055511151231257827,"
                                b"123456789012345678901234567890,2.2250738585072011e-308\n",
    "spaces and tabs": b"  q1 ,\tq2,deviation1 , deviation2\t\n 1 ,\t2\t, 3,4 \n",
    "form feed": H + b"\n\f1,2,3,4\n",
    "vertical tab": H + b"\n1,2,3,4\v\n",
    "no-break space": H + b"\n1,\xa02,3,4\n",
    "empty field": H + b"\n1,,3,4\n",
    "trailing comma": H + b"\n1,2,3,4,\n",
    "short row": H + b"\n1,2,3\n",
    "two points": H + b"\n1.2.3,2,3,4\n",
    "bare exponent": H + b"\n1e,2,3,4\n",
    "exponent only": H + b"\ne5,2,3,4\n",
    "two signs": H + b"\n+-1,2,3,4\n",
    "comment after the values": H + b"\n1,2,3,4 # ok\n",
    "comments and blank lines": b"# kamdtw reference\n\n   \n\t# indented\n" + H + b"\n# between\n1,2,3,4\n \t\n",
    "nul byte": H + b"\n1,2,3,4\n\0",
    "byte order mark": b"\xef\xbb\xbf" + H + b"\n1,2,3,4\n",
    "utf-8 comment": "# Grüße, 温度\n".encode() + H + b"\n1,2,3,4\n",
    "invalid utf-8 comment": b"# \xff\xfe\n" + H + b"\n1,2,3,4\n",
    "arabic-indic digit": H + "\n1,\u0662,3,4\n".encode(),
    "next line character": H + b"\n1,\x852,3,4\n",
    "header of three joints": b"q1,q2,q3,deviation1,deviation2,deviation3\n1,2,3,4,5,6\n",
    "header missing": b"1,2,3,4\n5,6,7,8\n",
    "header with an extra column": H + b",time\n1,2,3,4,5\n",
    "header in capitals": b"Q1,Q2,DEVIATION1,DEVIATION2\n1,2,3,4\n",
    "header only": H + b"\n",
    "empty": b"",
    "only comments": b"# nothing\n# here\n",
    "with qd and qdd": M + b"\n1,2,3,4,5,6,7,8\n-1,.5,0,1e-3,2.,-0,9,10\n",
    "with qd and qdd, spaced": b" q1,q2 ,deviation1,deviation2,\tqd1,qd2,qdd1 ,qdd2 \r\n1,2,3,4,5,6,7,8\r\n",
    "qd and qdd in a short row": M + b"\n1,2,3,4,5,6,7\n",
    "qd and qdd, a row without them": M + b"\n1,2,3,4\n",
    "qd without qdd": H + b",qd1,qd2\n1,2,3,4,5,6\n",
    "qdd before qd": H + b",qdd1,qdd2,qd1,qd2\n1,2,3,4,5,6,7,8\n",
    "qd and qdd and one more": M + b",time\n1,2,3,4,5,6,7,8,9\n",
    "qd of three joints": b"q1,q2,q3,deviation1,deviation2,deviation3,qd1,qd2,qd3,qdd1,qdd2,qdd3\n" + b"1," * 11 + b"1\n",
    "qd of one joint": b"q1,deviation1,qd1,qdd1\n1,2,3,4\n",
    "qd not finite": M + b"\n1,2,3,4,5,inf,7,8\n",
    "a row of qd and qdd in a file without": H + b"\n1,2,3,4,5,6,7,8\n",
}


@pytest.fixture(scope="module")
def c_parser(tmp_path_factory):
    exe = tmp_path_factory.mktemp("reference") / "reference_dump"
    sources = [SRC / "kamdtw" / "reference_csv.c", *sorted((SRC / "common").glob("*.c"))]
    subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-O1", "-Wall", "-Werror", "-I", str(SRC),
                    str(HERE / "native" / "reference_dump.c"), *map(str, sources), "-o", str(exe), "-lm"], check=True)
    return exe


def read_with_c(exe, path: Path):
    out = subprocess.run([str(exe), str(path), "2"], capture_output=True, timeout=60, check=True).stdout
    first, *rows = out.decode("latin-1").rstrip("\n").split("\n")     # messages may hold \f, \v, \x85
    if first.startswith("error "):
        return first[len("error "):]
    values = [[struct.unpack("<d", bytes.fromhex(h)[::-1])[0] for h in row.split()] for row in rows]
    assert int(first.split()[1]) == len(values)
    return values


def read_with_python(path: Path):
    try:
        samples = read_reference_samples(path, n_joints=2)
    except ReferenceFormatError as exc:
        return str(exc)
    columns = [c for c in samples if c is not None]
    return [[float(v) for c in columns for v in c[r]] for r in range(samples.q.shape[0])]


def same_bits(a, b) -> bool:
    return [[struct.pack("<d", x) for x in row] for row in a] == [[struct.pack("<d", x) for x in row] for row in b]


@pytest.mark.parametrize("name", list(FILES))
def test_both_parsers_agree(name, c_parser, tmp_path):
    path = tmp_path / "ref.csv"
    path.write_bytes(FILES[name])
    from_c, from_python = read_with_c(c_parser, path), read_with_python(path)
    if isinstance(from_c, str) or isinstance(from_python, str):
        assert from_c == from_python                     # both refuse, with the same message
        assert " line " in from_c or " is empty" in from_c or "NUL" in from_c
    else:
        assert same_bits(from_c, from_python)


NO_TEXT_FILE = ["fifo", "device", "folder", "too large"]


def no_text_file(kind: str, tmp_path: Path, limit: int) -> Path:
    """A FIFO (opening it for reading blocks until a writer comes), /dev/zero (no end), a folder, or
    a sparse file one byte beyond the readers' limit."""
    path = {"fifo": tmp_path / "pipe", "device": Path("/dev/zero"), "folder": tmp_path, "too large": tmp_path / "big"}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "too large":
        with open(path, "wb") as fh:
            fh.truncate(limit + 1)
    return path


@pytest.mark.parametrize("kind", NO_TEXT_FILE)
def test_both_parsers_refuse_what_is_no_regular_file_unread(kind, c_parser, tmp_path):
    """The Python reader read whole whatever it was given (/dev/zero until the memory ran out) and a
    FIFO blocked it: now it refuses what the FMU's does, with its message, in a bounded child."""
    from bounded import GIB, run_bounded
    from harness.detect.reference import MAX_FILE_BYTES
    path = no_text_file(kind, tmp_path, MAX_FILE_BYTES)
    done = run_bounded("import sys\nfrom harness.detect.reference import read_reference\ntry:\n"
                       "    read_reference(sys.argv[1], n_joints=2)\nexcept ValueError as exc:\n    print(exc)\n",
                       str(path), memory=GIB, timeout=60)
    assert done.stdout.strip() == read_with_c(c_parser, path), done.stderr
    assert done.stdout.startswith(f"cannot read reference file '{path}': it is ")


REFUSED = ["cr only", "stray cr in a row", "cr at the very end", "cr in a comment", "hex float", "hex integer",
           "digit separator", "decimal comma", "inf", "nan", "signed infinity", "overflow",
           "just beyond the largest double", "form feed", "vertical tab", "no-break space", "empty field",
           "trailing comma", "short row", "two points", "bare exponent", "exponent only", "two signs",
           "comment after the values", "nul byte", "byte order mark", "arabic-indic digit", "next line character",
           "header of three joints", "header missing", "header with an extra column", "header in capitals",
           "empty", "only comments", "qd and qdd in a short row", "qd and qdd, a row without them", "qd without qdd",
           "qdd before qd", "qd and qdd and one more", "qd of three joints", "qd of one joint", "qd not finite",
           "a row of qd and qdd in a file without"]


@pytest.mark.parametrize("name", list(FILES))
def test_the_format_decides(name, tmp_path):
    """What the format accepts and refuses, independently of either parser's agreement."""
    path = tmp_path / "ref.csv"
    path.write_bytes(FILES[name])
    if name in REFUSED:
        with pytest.raises(ReferenceFormatError):
            read_reference(path, n_joints=2)
    else:
        read_reference(path, n_joints=2)


def test_values_are_the_nearest_doubles(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_bytes(FILES["many digits and a tie"])
    q, dev = read_reference(path, n_joints=2)
    assert q[0, 0] == 9007199254740992.0                  # the tie goes to the even neighbour
    assert q[0, 1] == 0.1 and dev[0, 0] == 1.2345678901234568e29 and dev[0, 1] == 2.225073858507201e-308


def test_a_header_of_no_joint_count_says_so(tmp_path):
    """Without nJoints the header gives the joint count; one that fits none is named as such (it
    was once 'header has 1 columns, expected 0')."""
    path = tmp_path / "ref.csv"
    path.write_bytes(b"q1\n1\n")
    with pytest.raises(ReferenceFormatError, match=r"line 1: the header is not q1\.\.qN,deviation1\.\.deviationN "
                                                   r"for any number of joints N"):
        read_reference(path)
    path.write_bytes(H + b"\n1,2,3,4\n")
    q, dev = read_reference(path)
    assert q.shape == (1, 2) and dev.tolist() == [[3.0, 4.0]]


def test_qd_and_qdd_are_read_where_the_file_has_them(tmp_path, c_parser):
    """The optional columns come back as the file has them, in both readers; a file without them has none."""
    path = tmp_path / "ref.csv"
    path.write_bytes(FILES["with qd and qdd"])
    samples = read_reference_samples(path)
    assert samples.q.tolist() == [[1, 2], [-1, 0.5]] and samples.deviation.tolist() == [[3, 4], [0, 1e-3]]
    assert samples.qd.tolist() == [[5, 6], [2, 0]] and samples.qdd.tolist() == [[7, 8], [9, 10]]
    assert subprocess.run([str(c_parser), str(path), "2"], capture_output=True, check=True).stdout.startswith(b"ok 2 motion")
    path.write_bytes(FILES["lf"])
    assert read_reference_samples(path).qd is None and read_reference_samples(path).qdd is None


def test_written_qd_and_qdd_read_back_exactly(tmp_path):
    from harness.detect.reference import write_reference
    rng = np.random.default_rng(3)
    q, dev, qd, qdd = (rng.normal(size=(7, 3)) * 10.0 ** rng.integers(-8, 8, size=(7, 3)) for _ in range(4))
    samples = read_reference_samples(write_reference(tmp_path / "r.csv", q, dev, "taught", qd=qd, qdd=qdd))
    for got, want in zip(samples, (q, dev, qd, qdd)):
        assert np.array_equal(got, want)
    with pytest.raises(ValueError, match="both qd and qdd"):
        write_reference(tmp_path / "r.csv", q, dev, qd=qd)
