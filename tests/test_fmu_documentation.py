"""Each FMU carries documentation/index.html (FMI 2.0, 2.2.7), generated from its variable table:
one row per variable of its modelDescription.xml, plain and packaged FMUs alike."""
import re
import xml.etree.ElementTree as ET
import zipfile
from html.parser import HTMLParser

import pytest

from harness.fmi.build import build_fmu


class FirstCells(HTMLParser):
    """The text of each table row's first cell (a variable's name)."""
    def __init__(self):
        super().__init__()
        self.names, self._cell, self._first = [], None, False

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self._first = True
        elif tag == "td" and self._first:
            self._cell, self._first = "", False

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.names.append(self._cell)
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


@pytest.mark.parametrize("model", ["KaMdtwDetector", "RobotDynamics"])
@pytest.mark.parametrize("packaged", [False, True])
def test_every_fmu_documents_each_of_its_variables(tmp_path, model, packaged):
    fmu = build_fmu(model, tmp_path, start_values={"nJoints": 5} if packaged else None)
    with zipfile.ZipFile(fmu) as zf:
        page = zf.read("documentation/index.html").decode()
        variables = [sv.get("name") for sv in ET.fromstring(zf.read("modelDescription.xml")).iter("ScalarVariable")]
    parser = FirstCells()
    parser.feed(page)
    # one row per variable, joint[1..maxJoints].x (and link[...]) as joint[k].x
    assert len(parser.names) == len(set(parser.names))
    assert set(parser.names) == {re.sub(r"^(joint|link)\[\d+\]", r"\1[k]", v) for v in variables}
    assert f"<h1>{model}</h1>" in page and "logStatusWarning" in page
