"""Python code run in a child process that cannot take the machine down with it: its address space
is limited (RLIMIT_AS) and it is killed after a timeout, for inputs that once made a reader block
forever (a FIFO) or fill the memory (/dev/zero, a large sparse file)."""
from __future__ import annotations

import os
import resource
import subprocess
import sys

GIB = 1 << 30


def run_bounded(code: str, *args: str, memory: int = 2 * GIB, timeout: float = 120) -> subprocess.CompletedProcess:
    """python -c code args in a child limited to `memory` bytes of address space, killed after
    `timeout` s (subprocess.TimeoutExpired then: the test fails, the machine stays up)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    # AddressSanitizer (preloaded by .ci/sanitize) reserves terabytes of address space for its shadow
    # memory and cannot start under RLIMIT_AS: there the timeout alone bounds the child
    sanitized = "libasan" in env.get("LD_PRELOAD", "")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout,
                          preexec_fn=None if sanitized else limit, env=env)


def kamdtw_bounded(*argv: object, memory: int = 2 * GIB, timeout: float = 120) -> subprocess.CompletedProcess:
    """The kamdtw command (harness.cli.main) on argv, bounded as run_bounded is."""
    return run_bounded("import sys; from harness.cli import main; sys.exit(main(sys.argv[1:]))",
                       *map(str, argv), memory=memory, timeout=timeout)
