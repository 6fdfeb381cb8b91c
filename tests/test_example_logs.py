"""The README's "From your robot's logs" as a user runs it: the example logs the project ships are
the ones `kamdtw example-logs` makes, and the README's commands print what the README says they
print, in a copy of examples/ur10e-logs/."""
import re
import shlex
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from harness import cli

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "examples" / "ur10e-logs"
README = ROOT / "README.md"


def readme_section() -> str:
    text = README.read_text()
    start = text.index("## From your robot's logs")
    return text[start:text.index("\n## ", start + 1)]


def session_block() -> list[str]:
    """The README's shell session of the example: its lines, `$ cd ...` first."""
    blocks = re.findall(r"```\n(\$ cd examples/ur10e-logs\n.*?)```", readme_section(), re.S)
    assert len(blocks) == 1, "the README's example session is not where this test looks for it"
    return blocks[0].splitlines()


def printed_as(expected: list[str]) -> re.Pattern:
    """A pattern of a command's output as the README prints it: its lines in order, `...` for any
    lines left out."""
    parts = [r"(?:.*\n)*?" if line == "..." else re.escape(line) + r"\n" for line in expected]
    return re.compile("".join(parts), re.M)


def test_the_shipped_logs_are_the_ones_the_command_makes(tmp_path, capsys):
    assert cli.main(["example-logs", "--out", str(tmp_path / "made")]) == 0
    printed = capsys.readouterr().out.split()
    made = sorted(p.relative_to(tmp_path / "made") for p in (tmp_path / "made").rglob("*") if p.is_file())
    shipped = sorted(p.relative_to(SHIPPED) for p in SHIPPED.rglob("*") if p.is_file() and p.name != "README.md")
    assert made == shipped and len(printed) == len(made)
    for name in made:
        if name.suffix == ".toml" or name.name == "events.csv":
            assert (tmp_path / "made" / name).read_text() == (SHIPPED / name).read_text(), name
        else:          # numbers as the layout writes them (6 significant digits, time to 0.1 ms)
            a = np.loadtxt(tmp_path / "made" / name, delimiter=",")
            b = np.loadtxt(SHIPPED / name, delimiter=",")
            assert a.shape == b.shape and a.shape[1] == 31, name
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6, err_msg=str(name))


def test_the_readme_shows_the_shipped_cell_file():
    shown = re.search(r"```toml\n# cell.toml\n(.*?)```", readme_section(), re.S)
    assert shown is not None
    assert tomllib.loads(shown.group(1)) == tomllib.loads((SHIPPED / "cell.toml").read_text())


def test_the_readme_example_runs_as_printed(tmp_path, monkeypatch, capsys):
    work = tmp_path / "ur10e-logs"
    shutil.copytree(SHIPPED, work)
    monkeypatch.chdir(work)
    lines = session_block()
    assert lines[0] == "$ cd examples/ur10e-logs"
    commands = [i for i, line in enumerate(lines) if line.startswith("$ ")][1:]
    assert len(commands) == 4
    for i, end in zip(commands, commands[1:] + [len(lines)]):
        argv = shlex.split(lines[i][2:])
        assert argv[0] == "kamdtw"
        code = cli.main(argv[1:])
        out, err = capsys.readouterr()
        assert code == 0, err
        assert "error" not in err
        expected = lines[i + 1:end]
        assert printed_as(expected).fullmatch(out), f"{lines[i]}\nprinted:\n{out}"


@pytest.mark.parametrize("kind", ["glitch", "twice"])
def test_the_logs_hold_what_the_readme_says_they_hold(kind):
    """A one-sample jump of J2's target current at the start/stop pose, and samples logged twice."""
    log = np.loadtxt(SHIPPED / "logs" / "nominal4.csv", delimiter=",")
    if kind == "glitch":
        target = log[:, 1 + 18:1 + 24]          # time, q, qd, current, then the target current
        jump = np.abs(np.diff(target, axis=0))
        # the glitch: up and back down on J2, at a sample where the arm is at rest
        k = int(np.argmax(jump[:, 1]))
        assert jump[k, 1] > 20 * np.median(jump[:, 1]) + 1.0 and abs(jump[k + 1, 1] - jump[k, 1]) < 0.2 * jump[k, 1]
        assert np.abs(log[k + 1, 7:13]).max() < 0.01
    else:
        assert np.any(np.all(log[1:] == log[:-1], axis=1))
