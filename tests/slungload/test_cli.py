"""The application's subcommands (slungload/cli.py, entry points of ``cosim.commands``)."""

from __future__ import annotations

from cosim.run import cli
from fmus.build import FMUS


def test_cli_build_picks_the_fmi_versions(capsys, fmus, fmus3, build_dir):
    assert cli.main(["build", "--fmi", "all", "--build-dir", str(build_dir)]) == 0
    assert capsys.readouterr().out.split() == [str(p) for s in FMUS for p in (fmus[s.name], fmus3[s.name])]
    assert cli.main(["build", "--fmi", "3", "--build-dir", str(build_dir)]) == 0
    assert capsys.readouterr().out.split() == [str(fmus3[s.name]) for s in FMUS]
