"""fmu_src/common/decimal.c, the FMUs' locale-free number text, against Python's float() and
%-formatting (correctly rounded, and independent of the C library's locale): random doubles,
random decimal texts, the exact midpoints between neighbouring doubles, the ends of the range."""
import math
import os
import random
import re
import struct
import subprocess
from decimal import Decimal, getcontext
from pathlib import Path

import pytest

from locale_de import build_german_locale


@pytest.fixture(scope="module")
def german_locale(tmp_path_factory):
    return build_german_locale(tmp_path_factory.mktemp("locale"))

HERE = Path(__file__).parent
SRC = HERE.parent / "fmu_src"
DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


def bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def from_bits(b: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", b))[0]


@pytest.fixture(scope="module")
def checker(tmp_path_factory):
    exe = tmp_path_factory.mktemp("decimal") / "decimal_check"
    subprocess.run([os.environ.get("CC", "cc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    "-I", str(SRC), str(HERE / "native" / "decimal_check.c"), str(SRC / "common" / "decimal.c"),
                    "-o", str(exe)], check=True)
    return exe


def ask(checker, commands, *args, env=None) -> list[str]:
    result = subprocess.run([str(checker), *args], input="".join(c + "\n" for c in commands), capture_output=True,
                            text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr
    answers = result.stdout.splitlines()
    assert len(answers) == len(commands)
    return answers


def expected_parse(text: str) -> tuple[int, int]:
    """(status, bits) by the format's rule: 0 a finite number, 1 not a number, 2 not finite."""
    body = text.lstrip("+-") if text[:1] in "+-" else text
    if body.lower() in ("inf", "infinity", "nan"):
        return 2, bits(float(text))
    if DECIMAL.fullmatch(text) is None:
        return 1, 0
    value = float(text)
    return (2 if math.isinf(value) else 0), bits(value)


def random_doubles(rng, n):
    out = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072009e-308, 2.2250738585072014e-308, 1.7976931348623157e308,
           1.0, 0.1, 0.3, 2.0 / 3, 1e16, 1e17, 123456789012345680.0, 1e-5, 1e-4, 9.5, 0.5, 1e22, 1e23, 2 ** 53, 2 ** 63]
    out += [float(10 ** k) for k in range(-5, 25)]
    while len(out) < n:
        x = from_bits(rng.getrandbits(64))
        if math.isfinite(x):
            out.append(x)
    return out


def significant_digits(text: str) -> int:
    mantissa = re.split("[eE]", text.lstrip("-"))[0].replace(".", "").lstrip("0").rstrip("0")
    return max(len(mantissa), 1)


def test_printing_is_printfs_g_and_the_shortest_reads_back(checker):
    rng = random.Random(1)
    xs = random_doubles(rng, 20000)
    digits = [17 if i % 3 == 0 else (0 if i % 3 == 1 else rng.randint(1, 16)) for i in range(len(xs))]
    answers = ask(checker, [f"f {bits(x):016x} {d}" for x, d in zip(xs, digits)])
    for x, d, got in zip(xs, digits, answers):
        if d > 0:
            assert got == f"%.{d}g" % x, (x, d)
        else:
            assert float(got) == x and math.copysign(1, float(got)) == math.copysign(1, x), (x, got)
            assert significant_digits(got) == significant_digits(repr(x)), (x, got)   # repr: the shortest
            exponent = math.floor(math.log10(abs(x))) if x else 0                      # %.17g's layout
            assert ("e" in got) == (exponent < -4 or exponent >= 17), (x, got)


def midpoints(rng, n):
    """Exact decimal midpoints between neighbouring doubles (ties), and texts a hair above and below."""
    getcontext().prec = 1200
    out = []
    for x in [5e-324, 2.2250738585072009e-308, 1.7976931348623157e308, 1.0, 9007199254740993.0] + \
            [abs(v) for v in random_doubles(rng, n)]:
        if x == 0 or math.isinf(x):
            continue
        up = math.nextafter(x, math.inf)
        mid = (Decimal(x) + Decimal(up)) / 2 if math.isfinite(up) else Decimal(x) + (Decimal(x) - Decimal(
            math.nextafter(x, 0))) / 2
        text = f"{mid:E}"
        mantissa, exponent = text.split("E")
        out += [text, mantissa + "0000000001E" + exponent, f"{mid - Decimal(10) ** (mid.adjusted() - 900):E}"]
    out += [f"{Decimal(2) ** -1075:E}", f"{Decimal(2) ** -1075 * Decimal('1.000000000000001'):E}"]
    return out


def random_texts(rng, n):
    out = []
    for i in range(n):
        ndigits = rng.choice([1, 2, 5, 15, 16, 17, 18, 19, 20, 25, 40, 790, 805, 1200])
        digits = "".join(rng.choice("0123456789") for _ in range(ndigits))
        point = rng.randint(0, ndigits)
        mantissa = digits[:point] + ("." if i % 4 else "") + digits[point:]
        exponent = rng.choice(["", f"e{rng.randint(-400, 400)}", f"E+{rng.randint(0, 30)}", f"e-{rng.randint(280, 340)}"])
        out.append(rng.choice(["", "-", "+"]) + ("00" if i % 7 == 0 else "") + mantissa + exponent)
    return out


NOT_NUMBERS = ["", "+", "-", ".", "e5", "1e", "1e+", "0x1p3", "0X10", "1_0", " 1", "1 ", "1,5", "1.5.2", "--1",
               "1e5.5", "\u0661", "infinit", "nan(1)", "1d5", "1f", "٣", "0,0", "+-1", "e", "1..2", "1e--3"]
NOT_FINITE = ["inf", "-inf", "+INF", "Infinity", "-infinity", "nan", "NaN", "-nan", "1e309", "-1e400",
              "1.7976931348623159e308", "9" * 400]


def test_parsing_rounds_correctly_and_follows_the_grammar(checker):
    rng = random.Random(2)
    xs = random_doubles(rng, 5000)
    texts = ([f"{x:.17g}" for x in xs] + [repr(x) for x in xs] + midpoints(rng, 1500) + random_texts(rng, 6000)
             + NOT_NUMBERS + NOT_FINITE + ["1.7976931348623157e308", "2.4703282292062328e-324", "2.4703282292062327e-324",
                                           "4.9406564584124654e-324", "1e-400", "0.0", "-0", "0e999999999999999999"])
    answers = ask(checker, [f"p {t}" for t in texts])
    for text, answer in zip(texts, answers):
        status, got = answer.split()
        want_status, want_bits = expected_parse(text)
        assert int(status) == want_status, text
        if want_status == 0 or text.lstrip("+-")[:1].isdigit():
            assert int(got, 16) == want_bits, text


def test_answers_do_not_depend_on_the_host_locale(checker, german_locale):
    """The same commands in a process whose C library formats with a decimal comma."""
    rng = random.Random(3)
    xs = random_doubles(rng, 300)
    commands = [f"f {bits(x):016x} {d}" for x in xs for d in (0, 17)] + [f"p {x:.17g}" for x in xs] + \
               [f"p {t}" for t in NOT_NUMBERS] + ["p 1,5", "p -2,32e-20"]
    plain = ask(checker, ["l"] + commands, "--host-locale", env={**os.environ, "LC_ALL": "C"})
    german = ask(checker, ["l"] + commands, "--host-locale", env={**os.environ, **german_locale})
    assert plain[0] == "1.5" and german[0] == "1,5"          # the C library itself does follow the locale
    assert german[1:] == plain[1:]
