"""The detector FMU in a host whose C locale writes numbers with a decimal comma (a German-locale
tool calls setlocale(LC_ALL, "")): it reads references and start values written with '.', and
writes taught references that read back exactly."""
import json
import os
import subprocess
import sys
import textwrap

import pytest

from locale_de import build_german_locale


@pytest.fixture(scope="module")
def german_locale(tmp_path_factory):
    return build_german_locale(tmp_path_factory.mktemp("locale"))


HOST = textwrap.dedent("""
    import ctypes, json, locale, sys
    import numpy as np
    locale.setlocale(locale.LC_ALL, "")                  # the host takes the user's locale
    libc = ctypes.CDLL(None)
    buf = ctypes.create_string_buffer(32)
    libc.snprintf(buf, 32, b"%.1f", ctypes.c_double(1.5))
    from harness.fmi.build import build_fmu
    from harness.fmi.driver import Fmu, FmuError
    from harness.detect.reference import read_reference, write_reference
    out, folder = {"libc": buf.value.decode()}, sys.argv[1]
    rng = np.random.default_rng(4)
    q, dev = rng.normal(size=(40, 6)), rng.normal(size=(40, 6))
    dev[3, 2], dev[4, 1], q[5, 0] = -2.32e-20, 1e-300, 12345.678
    ref = write_reference(folder + "/given.csv", q, dev)
    steps = lambda fmu, n, teach: [fmu.set({**{f"joint[{k + 1}].q": q[s, k] for k in range(6)},
                                           **{f"joint[{k + 1}].tau": dev[s, k] for k in range(6)},
                                           "teach": teach}) or fmu.do_step(0.008) for s in range(n)]
    try:                                                  # a reference written with '.'
        with Fmu(build_fmu("KaMdtwDetector", folder), start_values={"referenceFile": str(ref), "window": 5}) as fmu:
            out["loaded"] = fmu.get(["referenceLength"])["referenceLength"]
    except FmuError as exc:
        out["loaded"] = str(exc)
    with Fmu(build_fmu("KaMdtwDetector", folder), start_values={"referenceOutputFile": folder + "/taught.csv",
                                                                "window": 5}) as fmu:
        steps(fmu, 40, True)
        steps(fmu, 1, False)                              # teach ends: the reference is written
    text = open(folder + "/taught.csv").read()
    out["taught_has_comma_numbers"] = any("," in line and line.count(",") != 11 for line in text.splitlines()[2:])
    try:
        tq, tdev = read_reference(folder + "/taught.csv")
        out["taught_exact"] = bool(np.array_equal(tq, q) and np.array_equal(tdev, dev))
    except ValueError as exc:
        out["taught_exact"] = str(exc)
    try:                                                  # read back by the FMU itself
        with Fmu(build_fmu("KaMdtwDetector", folder), start_values={"referenceFile": folder + "/taught.csv",
                                                                    "window": 5}) as fmu:
            out["reloaded"] = fmu.get(["referenceLength"])["referenceLength"]
    except FmuError as exc:
        out["reloaded"] = str(exc)
    packaged = build_fmu("KaMdtwDetector", folder, filename="Packaged.fmu", resources={"reference.csv": ref},
                         start_values={"referenceFile": "reference.csv", "window": 7, "lever.min": 0.0025,
                                       "joint[2].threshold": 0.125, "force.z": -0.5})
    try:                                                  # start values applied by the FMU from startValues.txt
        with Fmu(packaged) as fmu:
            out["packaged"] = fmu.get(["window", "lever.min", "joint[2].threshold", "force.z", "referenceLength"])
    except FmuError as exc:
        out["packaged"] = str(exc)
    print(json.dumps(out))
""")


def test_detector_in_a_german_locale_host(tmp_path, german_locale):
    env = {**os.environ, **german_locale}
    result = subprocess.run([sys.executable, "-c", HOST, str(tmp_path)], capture_output=True, text=True, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    out = json.loads(result.stdout.splitlines()[-1])
    assert out["libc"] == "1,5"                            # the host's C library does use the comma
    assert out["loaded"] == 40
    assert not out["taught_has_comma_numbers"] and out["taught_exact"] is True
    assert out["reloaded"] == 40
    assert out["packaged"] == {"window": 7, "lever.min": 0.0025, "joint[2].threshold": 0.125, "force.z": -0.5,
                               "referenceLength": 40}
