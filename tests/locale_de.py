"""A German locale (LC_NUMERIC with a decimal comma) for tests of code that must not depend on the
host's locale: de_DE.UTF-8 compiled by localedef into a folder of its own, used through LOCPATH.
CI installs the locale sources (.ci/install-tools: the Debian package `locales`)."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

SOURCES = Path("/usr/share/i18n/locales/de_DE")
NAME = "de_DE.UTF-8"


def build_german_locale(folder: Path) -> dict:
    """The environment variables under which a process finds de_DE.UTF-8 (LOCPATH=folder). Skips
    only where the locale sources are missing and cannot be installed (not root); as root, which
    CI is, their absence fails the test."""
    if not SOURCES.exists() or shutil.which("localedef") is None:
        if os.geteuid() != 0:
            pytest.skip(f"{SOURCES} or localedef is missing and installing it needs root (.ci/install-tools)")
        pytest.fail(f"{SOURCES} or localedef is missing: run .ci/install-tools (Debian package 'locales')")
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / NAME).exists():
        result = subprocess.run(["localedef", "-i", "de_DE", "-f", "UTF-8", str(folder / NAME)],
                                capture_output=True, text=True, timeout=300)
        # localedef exits 1 for mere warnings; the compiled locale is what counts
        assert (folder / NAME / "LC_NUMERIC").exists(), result.stderr
    return {"LOCPATH": str(folder), "LC_ALL": NAME}
