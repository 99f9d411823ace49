"""The FMI 2.0 callbacks the master gives its FMUs: our own logger proxy, untouched by fmpy."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]

SCRIPT = textwrap.dedent("""
    import gc, sys
    import fmpy
    from cosim.fmi.adapter import _LOG
    from cosim.fmi.block import FmuBlock

    path = sys.argv[1]
    block = FmuBlock("plant", path, 1e-3)
    block.setup(0.0)
    a = block._adapter

    def provoke():
        _LOG.clear()
        status = a.fmu.dll.fmi2EnterInitializationMode(a.comp)  # illegal in step mode: logged
        return status, list(_LOG.get("plant", []))

    print("before", *provoke())
    seen = []
    # fmpy's own run with its own logger: fmpy's native proxy is re-pointed at that logger, which
    # is freed when simulate_fmu returns
    fmpy.simulate_fmu(path, stop_time=0.002, output_interval=1e-3, logger=lambda *a: seen.append(a))
    gc.collect()
    junk = [bytearray(64) for _ in range(20000)]  # reuse the freed memory
    print("after", *provoke())
    print("fmpy-logger", len(seen))
    block.close()
""")


def test_our_fmus_still_log_after_fmpy_simulate_fmu_with_a_logger(fmus, tmp_path):
    """With fmpy's shared proxy, an FMU of ours logging after ``fmpy.simulate_fmu(logger=...)``
    called freed memory (a segfault, or heap corruption at exit). Our proxy formats the message
    (no ``%`` left) and files it under the instance, before and after."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(fmus["plant"])],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = dict(line.split(" ", 1) for line in proc.stdout.splitlines())
    for when in ("before", "after"):
        assert lines[when].startswith("3 ")  # fmi2Error
        assert "fmi2EnterInitializationMode" in lines[when] and "%" not in lines[when]
    assert "step mode" in lines["before"]
    # fmpy's logger saw no message of ours
    assert lines["fmpy-logger"] == "0"
