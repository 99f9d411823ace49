"""The command line's own behaviour: its version, a sweep file given to run, a closed pipe."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata

from cosim.run import cli


def test_version_names_the_distribution_fmpy_and_python(capsys):
    try:
        cli.main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"slungload {metadata.version('slungload')} (fmpy {metadata.version('fmpy')}, Python ")


def test_run_of_a_sweep_file_says_it_is_a_sweep(tmp_path, capsys):
    sweep = tmp_path / "campaign.yaml"
    sweep.write_text("base: default\ngrid:\n  plant.m_load: [1.0, 2.0]\n")
    assert cli.main(["run", str(sweep), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{sweep} is a sweep file" in err and f"slungload sweep {sweep} --out DIR" in err
    assert not (tmp_path / "out").exists()


def test_inspect_into_a_closed_pipe_ends_without_a_traceback(tiny_fmu):
    """``slungload inspect X.fmu | head -1``: the reader is gone before the listing is written (its end
    of the pipe closed first, so the write fails for sure); the command stops quietly, no traceback."""
    import os

    code = "import sys; from cosim.run.cli import main; sys.exit(main(sys.argv[1:]))"
    r, w = os.pipe()
    os.close(r)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code, "inspect", str(tiny_fmu)], stdout=w, stderr=subprocess.PIPE, timeout=60
        )
    finally:
        os.close(w)
    err = proc.stderr.decode()
    assert proc.returncode == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_inspect_shows_the_variables_descriptions(tiny_lib, tmp_path, capsys):
    import re
    import zipfile

    import fmpy

    from tests.cosim.conftest import tiny_model_description

    xml = re.sub(r'(<ScalarVariable name="([^"]+)")', r'\1 description="what \2 means"', tiny_model_description())
    path = tmp_path / "described.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(tiny_lib, f"binaries/{fmpy.platform}/tiny.so")
    names = re.findall(r'<ScalarVariable name="([^"]+)"', xml)
    cli.main(["inspect", str(path)])
    out = capsys.readouterr().out
    assert names and all(f"what {n} means" in out for n in names)
