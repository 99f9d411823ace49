"""The catalogue of hostile and careless inputs (issue 11): one case per item, each through the
command line, each ending in a clear error before the run, a recorded failure with every file
complete, a documented warning, or (for inputs that used to be misread) a correct run.

The counts by verdict are printed in the terminal summary."""

from __future__ import annotations

import collections
import json
import os
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from cosim.blocks import FunctionBlock
from cosim.observe.mcaplog import STATUS_TOPIC, read_mcap, read_status
from cosim.run import cli
from cosim.run.outputs import LOCK_NAME, RunFolder
from cosim.scenario.registry import register_controller
from slungload import defaults

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
BASE = "name: t\nsimulation: {duration: 0.1, step: 0.001}\ncontroller: {name: none}\n"
ERROR, RECORDED, WARNING, OK = (
    "clear error before the run",
    "recorded failure, files complete",
    "documented warning",
    "read correctly now",
)
_COUNTS: collections.Counter[str] = collections.Counter()


def summary_lines() -> list[str]:
    """The counts by verdict, printed in the terminal summary (tests/cosim/conftest.py)."""
    if not _COUNTS:
        return []
    return [f"catalogue of bad inputs: {sum(_COUNTS.values())} cases"] + [
        f"  {v}: {n}" for v, n in sorted(_COUNTS.items())
    ]


@pytest.fixture(autouse=True)
def _plant(plant_fmu):
    return plant_fmu


def _signal_controller(signum: int, at: float) -> Callable[..., FunctionBlock]:
    def factory(name, step, gains, nominal):
        def law(t, u):
            if t >= at:
                os.kill(os.getpid(), signum)
            return {}

        return FunctionBlock(name, step, {}, {w: 1 for w in defaults.WRENCH}, law)

    return factory


def _huge_controller(name, step, gains, nominal):
    """Commands 1e300 N from 0.05 s on (finite values whose squares overflow), then NaN from 0.08 s."""
    return FunctionBlock(
        name,
        step,
        {},
        {w: 1 for w in defaults.WRENCH},
        lambda t, u: {"F_x": 1e300 if t >= 0.05 else 0.0, "F_y": float("nan") if t >= 0.08 else 0.0},
    )


def _startup_interrupt(name, step, gains, nominal):
    raise KeyboardInterrupt


register_controller("cat-sigterm", _signal_controller(signal.SIGTERM, 0.05))
register_controller("cat-sighup", _signal_controller(signal.SIGHUP, 0.05))
register_controller("cat-huge", _huge_controller)
register_controller("cat-startup-ctrl-c", _startup_interrupt)


@dataclass
class Case:
    """One catalogue entry: a scenario text (or a set-up function) and what must come of it."""

    id: str
    verdict: str
    fragment: str
    scenario: str | None = None
    setup: Callable[[Path], list[str]] | None = None  # builds the CLI arguments in tmp_path
    status: str = "error"  # kpis.json status of a recorded failure


def _sc(tmp: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def _run_args(text: str, extra: tuple[str, ...] = ()) -> Callable[[Path], list[str]]:
    return lambda tmp: ["run", str(_sc(tmp, text)), "--out", str(tmp / "out"), "--no-plots", *extra]


# --- set-ups of the cases that need more than a scenario text -------------------------------------
def _random_bytes(tmp):
    import numpy as np

    (tmp / "r.yaml").write_bytes(np.random.default_rng(11).bytes(4096))
    return ["run", str(tmp / "r.yaml"), "--out", str(tmp / "out")]


def _validate_every_file(tmp):
    import numpy as np

    (tmp / "a.yaml").write_bytes(np.random.default_rng(12).bytes(512))
    _sc(tmp, "name: x\nsimulation: {duration: fast}\n", "b.yaml")
    return ["validate", str(tmp / "a.yaml"), str(tmp / "b.yaml"), str(SCENARIOS / "uncontrolled_wind.yaml")]


def _out_is_file(tmp):
    (tmp / "f").write_text("x")
    return ["run", str(_sc(tmp, BASE)), "--out", str(tmp / "f")]


def _out_under_file(tmp):
    (tmp / "f").write_text("x")
    return ["run", str(_sc(tmp, BASE)), "--out", str(tmp / "f" / "sub")]


def _out_read_only(tmp):
    if os.geteuid() == 0:  # root writes through permissions: use a file system that refuses
        return ["run", str(_sc(tmp, BASE)), "--out", "/sys/slungload-catalogue-out"]
    ro = tmp / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    return ["run", str(_sc(tmp, BASE)), "--out", str(ro / "out")]


def _report_out_file(tmp):
    (tmp / "f").write_text("x")
    return ["report", "--out", str(tmp / "f"), "--scenarios", str(tmp), "--only", "none"]


def _big_file(tmp):
    with (tmp / "big.yaml").open("wb") as fh:
        fh.truncate(50 * 2**20)
    return ["validate", str(tmp / "big.yaml")]


def _alias_bomb(tmp):
    text = "name: t\nsimulation: {duration: 0.1}\nlols:\n  a: &a [x, x, x, x, x, x, x, x, x]\n"
    for i in range(1, 9):
        prev, cur = chr(96 + i), chr(97 + i)
        text += f"  {cur}: &{cur} [" + ", ".join([f"*{prev}"] * 9) + "]\n"
    return ["validate", str(_sc(tmp, text))]


def _second_run_refused(tmp):
    holder = RunFolder(tmp / "out", "first-run").open()
    _HELD.append(holder)
    return ["run", str(_sc(tmp, BASE)), "--out", str(tmp / "out")]


_HELD: list[RunFolder] = []


def _recover_held(tmp):
    (tmp / "out").mkdir()
    (tmp / "out" / "run.mcap.partial").write_bytes(b"\x89MCAP0\r\n")
    _HELD.append(RunFolder(tmp / "out", "live-run").open(remove_stale=False))
    return ["recover", str(tmp / "out")]


def _recover_nothing(tmp):
    (tmp / "out").mkdir()
    return ["recover", str(tmp / "out")]


def _code_validate(tmp):
    return ["validate", str(_sc(tmp, BASE.replace("name: none", "name: 'this:nope'")))]


def _code_allowed(tmp):
    text = (
        "name: t\nsimulation: {duration: 0.1, step: 0.001}\n"
        "controller: {name: 'tests.cosim.scenario.test_registry:pd_factory', gains: {kp: 1.0}}\n"
    )
    return ["run", str(_sc(tmp, text)), "--out", str(tmp / "out"), "--no-plots", "--allow-code"]


NEW_CASES = [
    # lost or corrupted data
    Case("second-run-into-a-held-folder", ERROR, "is in use by another run (pid", setup=_second_run_refused),
    Case("recover-a-live-run", ERROR, "is in use by another run (pid", setup=_recover_held),
    Case("recover-without-a-log", ERROR, "no run.mcap or run.mcap.partial to recover", setup=_recover_nothing),
    Case(
        "sigterm-mid-run",
        RECORDED,
        "interrupted (SIGTERM) at 0.05 s",
        scenario=BASE.replace("name: none", "name: cat-sigterm"),
        status="interrupted",
    ),
    Case(
        "sighup-mid-run",
        RECORDED,
        "interrupted (SIGHUP) at 0.05 s",
        scenario=BASE.replace("name: none", "name: cat-sighup"),
        status="interrupted",
    ),
    Case(
        "negative-t0",
        OK,
        "ok: 0.1 s simulated",
        scenario="name: t\nsimulation: {duration: 0.1, step: 0.001, t0: -0.05}\ncontroller: {name: none}\n",
    ),
    # tracebacks and hangs
    Case("random-bytes-scenario", ERROR, "not a text file in UTF-8", setup=_random_bytes),
    Case("validate-reports-every-file", ERROR, "b.yaml: 1 problem", setup=_validate_every_file),
    Case("out-is-a-file", ERROR, "is a file, not a folder", setup=_out_is_file),
    Case("out-under-a-file", ERROR, "is a file, not a folder", setup=_out_under_file),
    Case("out-read-only", ERROR, "output folder", setup=_out_read_only),
    Case("report-out-is-a-file", ERROR, "is a file, not a folder", setup=_report_out_file),
    Case(
        "event-sets-nan",
        ERROR,
        "key 'events[0].set.plant.m_load': nan is not a finite number",
        scenario=BASE + "events:\n  - {at: 0.05, set: {plant.m_load: .nan}}\n",
    ),
    Case(
        "event-sets-a-refused-value",
        RECORDED,
        "t = 0.05 s: block 'plant' failed: an event set parameter 'm_load' = -1.0",
        scenario=BASE + "events:\n  - {at: 0.05, set: {plant.m_load: -1}}\n",
    ),
    Case(
        "duration-1e9",
        ERROR,
        "above the limit of 1 GiB (cosim.scenario.assemble.MAX_RECORD_BYTES)",
        scenario="name: t\nsimulation: {duration: 1.0e9}\ncontroller: {name: none}\n",
    ),
    Case("alias-bomb", ERROR, "cosim.scenario.load.MAX_YAML_NODES", setup=_alias_bomb),
    Case("50-MB-scenario", ERROR, "above the limit of 262144 bytes", setup=_big_file),
    Case(
        "overflow-in-the-nan-check",
        RECORDED,
        "t = 0.08 s: block 'controller' output 'F_y' is nan",
        scenario=BASE.replace("name: none", "name: cat-huge"),
    ),
    Case(
        "ctrl-c-during-start-up", ERROR, "interrupted", scenario=BASE.replace("name: none", "name: cat-startup-ctrl-c")
    ),
    # security
    Case(
        "code-in-a-scenario-refused",
        ERROR,
        "names Python code to import",
        scenario=BASE.replace("name: none", "name: 'this:nope'"),
    ),
    Case("code-in-a-scenario-not-imported-by-validate", WARNING, "note: ", setup=_code_validate),
    Case("code-allowed-by-flag", OK, "ok: 0.1 s simulated", setup=_code_allowed),
    # input validation
    Case(
        "event-after-the-end",
        ERROR,
        "event at 5 s is after the end of the run (0.1 s",
        scenario=BASE + "events:\n  - {at: 5, set: {'actuator.motor_ok[1]': 0}}\n",
    ),
    Case(
        "disturbance-after-the-end",
        ERROR,
        "disturbance starts at 3 s, after the end of the run",
        scenario=BASE + "disturbances:\n  - {body: load, profile: step, value: [1, 0, 0], start: 3}\n",
    ),
    Case(
        "logging-above-base-rate",
        ERROR,
        "5000 Hz is above the base rate 1000 Hz",
        scenario=BASE + "logging: {rate: 5000}\n",
    ),
    Case(
        "logging-records-only-the-ends",
        ERROR,
        "records only the first and the last instant",
        scenario=BASE + "logging: {rate: 0.5}\n",
    ),
    Case(
        "boolean-set-to-0.5",
        ERROR,
        "'motor_ok[1]' is a Boolean: give true/false (or 1/0), got 0.5",
        scenario=BASE + "events:\n  - {at: 0.05, set: {'actuator.motor_ok[1]': 0.5}}\n",
    ),
    Case(
        "integer-set-to-0.5",
        ERROR,
        "'mode' is an Integer: got 0.5, not a whole number",
        scenario=BASE + "parameters: {actuator.mode: 0.5}\n",
    ),
    Case(
        "expect-unknown-kpi",
        ERROR,
        "no KPI 'respons_time_s.q6'",
        scenario=BASE + "expect:\n  - {kpi: respons_time_s.q6, lt: 1}\n",
    ),
    Case(
        "expect-unknown-signal",
        ERROR,
        "no signal 'plant.qq[6]' in the record",
        scenario=BASE + "expect:\n  - {signal: 'plant.qq[6]', lt: 1}\n",
    ),
    Case(
        "1e308-is-a-number",
        OK,
        "ok: 0.1 s simulated",
        scenario="name: t\nsimulation: {duration: 1e-1, step: 1e-3}\ncontroller: {name: none}\n"
        "disturbances:\n  - {body: load, profile: step, value: [1e-308, 0, 0], start: 5e-2}\n",
    ),
    Case(
        "1e400-is-not-finite",
        ERROR,
        "key 'simulation.duration': inf is not a finite number",
        scenario="name: t\nsimulation: {duration: 1e400}\n",
    ),
]

# the clear errors that were already clear (tests/cosim/scenario/test_load.py, test_assemble.py, test_run.py), kept
KEPT_CASES = [
    Case(
        "unknown-key",
        ERROR,
        "key 'simulation.speed': unknown key",
        scenario="name: x\nsimulation: {duration: 1, speed: 3}\n",
    ),
    Case("wrong-type", ERROR, "expected number, got str 'fast'", scenario="name: x\nsimulation: {duration: fast}\n"),
    Case("missing-simulation", ERROR, "'simulation' is required", scenario="name: x\n"),
    Case(
        "bad-port-reference",
        ERROR,
        "expected 'block.port'",
        scenario="name: x\nsimulation: {duration: 1}\nevents:\n  - {at: 1, set: {motor: 0}}\n",
    ),
    Case(
        "bad-enum",
        ERROR,
        "expected one of constant, step, ramp, got 'sky'",
        scenario="name: x\nsimulation: {duration: 1}\ndisturbances:\n  - {body: load, profile: sky, value: 1}\n",
    ),
    Case(
        "unknown-body",
        ERROR,
        "key 'disturbances[0]': the default system names no body 'sky' (known: platform, load)",
        scenario="name: x\nsimulation: {duration: 1}\ndisturbances:\n  - {body: sky, profile: ramp, value: 1}\n",
    ),
    Case(
        "body-and-port",
        ERROR,
        "give exactly one of: body, port",
        scenario="name: x\nsimulation: {duration: 1}\ndisturbances:\n  - {body: load, port: plant.F_x, profile: step, value: 1}\n",
    ),
    Case(
        "expect-without-bound",
        ERROR,
        "give at least one of: lt, le, gt, ge, eq",
        scenario="name: x\nsimulation: {duration: 1}\nexpect:\n  - {signal: 'plant.q[1]'}\n",
    ),
    Case("duplicate-key", ERROR, "key 'name': duplicate key", scenario="name: x\nname: y\nsimulation: {duration: 1}\n"),
    Case("not-a-mapping", ERROR, "must be a mapping", scenario="- just\n- a list\n"),
    Case("malformed-yaml", ERROR, "not valid YAML", scenario="name: x\nsimulation: {duration: 1\n  bad: [\n"),
    Case(
        "unsafe-yaml-tag",
        ERROR,
        "not valid YAML",
        scenario="name: !!python/object/apply:os.system ['echo hi']\nsimulation: {duration: 1}\n",
    ),
    Case("missing-file", ERROR, "cannot read scenario file", setup=lambda tmp: ["run", str(tmp / "none.yaml")]),
    Case(
        "negative-duration",
        ERROR,
        "-1 is less than or equal to the minimum of 0",
        scenario="name: x\nsimulation: {duration: -1}\n",
    ),
    Case("unknown-parameter", ERROR, "no such parameter 'nope'", scenario=BASE + "parameters: {plant.nope: 1}\n"),
    Case(
        "parameter-size",
        ERROR,
        "'I_platform' has 3 elements, got 2 values",
        scenario=BASE + "parameters: {plant.I_platform: [1, 2]}\n",
    ),
    Case(
        "parameter-of-no-block", ERROR, "block 'crane': no such block", scenario=BASE + "parameters: {crane.mass: 3}\n"
    ),
    Case(
        "initial-state-size",
        ERROR,
        "'q_start' has 7 elements, got 2 values",
        scenario=BASE + "initial_state: {q: [0.1, 0.2]}\n",
    ),
    Case("remove-unknown-block", ERROR, "no default block 'ghost'", scenario=BASE + "system: {remove: [ghost]}\n"),
    Case(
        "gains-to-none", ERROR, "takes no gains", scenario=BASE.replace("{name: none}", "{name: none, gains: {kp: 1}}")
    ),
    Case(
        "disturb-missing-port",
        ERROR,
        "no input 'plant.F_nowhere'",
        scenario=BASE + "disturbances:\n  - {port: plant.F_nowhere, profile: step, value: 1}\n",
    ),
    Case(
        "event-on-an-output",
        ERROR,
        "no unconnected input or tunable parameter 'q[1]'",
        scenario=BASE + "events:\n  - at: 0.05\n    set: {'plant.q[1]': 1.0}\n",
    ),
    Case(
        "unknown-controller", ERROR, "unknown controller 'nobody'", scenario=BASE.replace("name: none", "name: nobody")
    ),
    Case(
        "missing-fmu-file",
        ERROR,
        "crane.fmu: no such file",
        scenario=BASE + "system:\n  blocks:\n    crane: {fmu: nowhere/crane.fmu}\n",
    ),
    Case(
        "missing-optional-package",
        ERROR,
        "pip install no-such-dist-xyz",
        scenario=BASE + "requires: [no-such-dist-xyz]\n",
    ),
    Case(
        "duration-not-a-multiple",
        ERROR,
        "is not a multiple of the step",
        scenario="name: t\nsimulation: {duration: 0.1005, step: 0.001}\n",
    ),
    Case(
        "step-not-a-multiple",
        ERROR,
        "is not an integer multiple of the base step",
        scenario="name: t\nsimulation: {duration: 0.1, step: 0.001}\ncontroller: {name: none, step: 0.0015}\n",
    ),
    Case(
        "feedback-without-estimator",
        ERROR,
        "needs an estimator block",
        scenario=BASE + "system: {remove: [estimator], feedback: estimator}\n",
    ),
]


def _files_complete(out: Path, status: str) -> None:
    """A recorded failure: run.mcap finalized and indexed, kpis.json and timing.json of the same run."""
    assert read_status(out / "run.mcap") is not None, "run.mcap is not finalized"
    log = read_mcap(out / "run.mcap")
    assert log[STATUS_TOPIC][0]["status"] == status
    kpis = json.loads((out / "kpis.json").read_text())
    timing = json.loads((out / "timing.json").read_text())
    assert kpis["status"] == timing["status"] == status
    assert kpis["run_id"] == timing["run_id"] and kpis["run_id"]
    assert timing["macro_steps"] > 0 and timing["simulated_s"] > 0  # what was done, not 0
    assert not (out / "run.mcap.partial").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.parametrize("case", NEW_CASES + KEPT_CASES, ids=lambda c: c.id)
def test_catalogue(case, tmp_path, capsys):
    args = case.setup(tmp_path) if case.setup else _run_args(case.scenario)(tmp_path)
    mods = set(sys.modules)
    try:
        code = cli.main(args)
    finally:
        for h in _HELD:
            h.close()
        _HELD.clear()
    cap = capsys.readouterr()
    text = cap.out + cap.err
    assert "Traceback" not in text
    assert case.fragment in text, text
    out = tmp_path / "out"
    if case.verdict == ERROR:
        assert code in (1, 2, 130), (code, text)
        assert not (out / "kpis.json").exists() and not (out / "run.mcap").exists()
    elif case.verdict == RECORDED:
        assert code >= 2, (code, text)
        _files_complete(out, case.status)
    elif case.verdict == WARNING:
        assert code == 0, text
    else:
        assert code == 0, text
        assert json.loads((out / "kpis.json").read_text())["status"] == "ok"
        assert read_mcap(out / "run.mcap")[STATUS_TOPIC][0]["status"] == "ok"
    assert "this" not in set(sys.modules) - mods, "a scenario imported code"
    _COUNTS[case.verdict] += 1


def test_stale_files_are_replaced_and_links_not_followed(tmp_path, capsys):
    """A run with --no-plots removes the plots.png of an earlier run; a failed run replaces its
    kpis.json; a planted link is replaced, its target untouched."""
    out = tmp_path / "out"
    ok = _sc(tmp_path, BASE)
    assert cli.main(["run", str(ok), "--out", str(out)]) == 0
    first = json.loads((out / "kpis.json").read_text())["run_id"]
    assert (out / "plots.png").exists()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (out / "timing.json").unlink()
    (out / "timing.json").symlink_to(victim)
    bad = _sc(tmp_path, BASE + "events:\n  - {at: 0.05, set: {plant.m_load: -1}}\n", "bad.yaml")
    assert cli.main(["run", str(bad), "--out", str(out), "--no-plots"]) == 2
    capsys.readouterr()
    assert not (out / "plots.png").exists()
    kpis = json.loads((out / "kpis.json").read_text())
    assert kpis["status"] == "error" and kpis["run_id"] != first
    assert victim.read_text() == "precious" and not (out / "timing.json").is_symlink()
    assert json.loads((out / "timing.json").read_text())["run_id"] == kpis["run_id"]
    assert (out / LOCK_NAME).exists()
    _COUNTS[RECORDED] += 1


def test_plots_name_their_run(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "out"
    assert cli.main(["run", str(_sc(tmp_path, BASE)), "--out", str(out)]) == 0
    capsys.readouterr()
    run_id = json.loads((out / "kpis.json").read_text())["run_id"]
    with Image.open(out / "plots.png") as im:
        assert im.text["run_id"] == run_id
    meta = {}
    from mcap.reader import make_reader

    with open(out / "run.mcap", "rb") as fh:
        for rec in make_reader(fh).iter_metadata():
            meta = dict(rec.metadata)
    assert meta["run_id"] == run_id == json.loads((out / "timing.json").read_text())["run_id"]
