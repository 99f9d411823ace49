"""The Model Exchange test FMUs (tests/cosim/mefmu): their variable tables, descriptions and packing."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy

__all__ = ["MODELS", "Var", "compile_me", "model_description", "pack_me_fmu"]

HERE = Path(__file__).parent
INT = 100  # Integer value references start here (models.h INT_BASE)


@dataclass(frozen=True)
class Var:
    """One variable: the same value reference as in models.h."""

    name: str
    vr: int
    causality: str = "local"
    variability: str = "continuous"
    start: str | None = None
    type: str = "Real"
    derivative: str | None = None  # the state this is the derivative of
    depends: tuple[str, ...] | None = None  # outputs: the inputs and states they depend on
    size: int = 1  # elements: an FMI 3.0 array of this size; FMI 2.0 scalars name[1].. at vr, vr + 1, ...


_TIME = Var("time", 0, "independent")

# name -> (variables, event indicator value reference or None)
MODELS: dict[str, tuple[tuple[Var, ...], int | None]] = {
    "BouncingBall": (
        (
            _TIME,
            Var("h", 1, "output", start="1", depends=("h",)),
            Var("der(h)", 2, derivative="h"),
            Var("v", 3, "output", start="0", depends=("v",)),
            Var("der(v)", 4, derivative="v"),
            Var("g", 5, "parameter", "fixed", "-9.81"),
            Var("e", 6, "parameter", "tunable", "0.7"),
            Var("v_min", 7, "parameter", "fixed", "0.1"),
            Var("bounces", INT + 1, "output", "discrete", type="Integer", depends=()),
        ),
        8,
    ),
    "Dahlquist": (
        (
            _TIME,
            Var("x", 1, "output", start="1", depends=("x",)),
            Var("der(x)", 2, derivative="x"),
            Var("k", 3, "parameter", "fixed", "1"),
            Var("x_reset", 4, "parameter", "fixed", "0"),
            Var("x_nominal", 5, "parameter", "fixed", "1"),
            Var("resets", INT + 1, "output", "discrete", type="Integer", depends=()),
        ),
        None,
    ),
    "VanDerPol": (
        (
            _TIME,
            Var("x0", 1, "output", start="2", depends=("x0",)),
            Var("der(x0)", 2, derivative="x0"),
            Var("x1", 3, "output", start="0", depends=("x1",)),
            Var("der(x1)", 4, derivative="x1"),
            Var("mu", 5, "parameter", "fixed", "1"),
        ),
        None,
    ),
    "Stair": (
        (
            _TIME,
            Var("period", 1, "parameter", "fixed", "1"),
            Var("counter", INT + 1, "output", "discrete", type="Integer", depends=()),
            Var("stop_count", INT + 2, "parameter", "fixed", "10", type="Integer"),
            Var("check_time", INT + 3, "parameter", "fixed", "1", type="Integer"),
        ),
        None,
    ),
    "Feedthrough": (
        (
            _TIME,
            Var("u", 1, "input", start="0"),
            Var("y", 2, "output", depends=("u", "x")),
            Var("x", 3, "output", start="0", depends=("x",)),
            Var("der(x)", 4, derivative="x"),
            Var("k", 5, "parameter", "tunable", "2"),
            Var("level", 6, "parameter", "fixed", "0.5"),
            Var("crossings", INT + 1, "output", "discrete", type="Integer", depends=()),
        ),
        7,
    ),
    "Trolley": (
        (
            _TIME,
            Var("v_cmd", 1, "input", start="0"),
            Var("p", 2, "output", start="0", depends=("p",)),
            Var("der(p)", 3, derivative="p"),
            Var("v", 4, "output", start="0", depends=("v",)),
            Var("der(v)", 5, derivative="v"),
            Var("a[1]", 6, "output", depends=("v_cmd", "v")),
            Var("a[2]", 7, "output", depends=()),
            Var("a[3]", 8, "output", depends=()),
            Var("tau", 9, "parameter", "fixed", "0.5"),
        ),
        None,
    ),
    "Sampled": (
        (
            _TIME,
            Var("u", 1, "input", start="0"),
            Var("ud", 2, "input", "discrete", start="0"),
            Var("x", 3, "output", start="0", depends=("x",)),
            Var("der(x)", 4, derivative="x"),
            Var("w", 5, "input", start="0", size=3),
            Var("discards", 8, "output", depends=()),
            Var("x_discard", 9, "parameter", "fixed", "1e300"),
            Var("ni", INT + 1, "input", "discrete", start="0", type="Integer"),
            Var("entries", INT + 2, "output", "discrete", type="Integer", depends=()),
        ),
        None,
    ),
}


def _scalars(variables: tuple[Var, ...]) -> tuple[Var, ...]:
    """FMI 2.0 has no arrays: an array variable becomes scalars ``name[k]`` at consecutive references."""
    out = []
    for v in variables:
        if v.size == 1:
            out.append(v)
        else:
            out += [
                Var(f"{v.name}[{k + 1}]", v.vr + k, v.causality, v.variability, v.start, v.type) for k in range(v.size)
            ]
    return tuple(out)


def _initial(v: Var) -> str:
    if v.causality == "output" and v.start is not None:
        return ' initial="exact"'
    if v.causality == "output" or v.derivative is not None:
        return ' initial="calculated"'
    return ""


def model_description(model: str, fmi_version: str = "2.0", experiment: str = "") -> str:
    """The modelDescription.xml of ``model`` (a key of :data:`MODELS`) for FMI 2.0 or 3.0.

    ``experiment`` is an optional ``<DefaultExperiment .../>`` element.
    """
    variables, z_vr = MODELS[model]
    nz = 1 if z_vr is not None else 0
    if fmi_version.startswith("3"):
        return _fmi3(model, variables, z_vr, experiment)
    variables = _scalars(variables)
    index = {v.name: k for k, v in enumerate(variables, start=1)}
    rows = []
    for v in variables:
        start = f' start="{v.start}"' if v.start is not None else ""
        der = f' derivative="{index[v.derivative]}"' if v.derivative else ""
        rows.append(
            f'    <ScalarVariable name="{v.name}" valueReference="{v.vr}" '
            f'causality="{v.causality}" variability="{v.variability}"{_initial(v)}>'
            f"<{v.type}{start}{der}/></ScalarVariable>"
        )
    outs = [
        f'      <Unknown index="{index[v.name]}" dependencies="{" ".join(str(index[d]) for d in v.depends or ())}"/>'
        for v in variables
        if v.causality == "output"
    ]
    ders = [
        f'      <Unknown index="{index[v.name]}" dependencies="{index[v.derivative]}"/>'
        for v in variables
        if v.derivative
    ]
    init = [
        f'      <Unknown index="{index[v.name]}"/>'
        for v in variables
        if (v.causality == "output" and v.start is None) or v.derivative
    ]
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            (
                f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{me-{model}}}" '
                f'numberOfEventIndicators="{nz}" generationTool="cosim tests">'
            ),
            '  <ModelExchange modelIdentifier="me2"/>',
            *([f"  {experiment}"] if experiment else []),
            "  <ModelVariables>",
            *rows,
            "  </ModelVariables>",
            "  <ModelStructure>",
            *(["    <Outputs>", *outs, "    </Outputs>"] if outs else []),
            *(["    <Derivatives>", *ders, "    </Derivatives>"] if ders else []),
            *(["    <InitialUnknowns>", *init, "    </InitialUnknowns>"] if init else []),
            "  </ModelStructure>",
            "</fmiModelDescription>",
            "",
        ]
    )


def _fmi3(model: str, variables: tuple[Var, ...], z_vr: int | None, experiment: str) -> str:
    vr = {v.name: v.vr for v in variables}
    rows = []
    for v in variables:
        typ = "Float64" if v.type == "Real" else "Int32"
        start = f' start="{" ".join([v.start] * v.size)}"' if v.start is not None else ""
        der = f' derivative="{vr[v.derivative]}"' if v.derivative else ""
        dims = f'><Dimension start="{v.size}"/></{typ}>' if v.size > 1 else "/>"
        rows.append(
            f'    <{typ} name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" '
            f'variability="{v.variability}"{_initial(v)}{start}{der}{dims}'
        )
    if z_vr is not None:
        rows.append(f'    <Float64 name="z" valueReference="{z_vr}" causality="local" variability="continuous"/>')
    struct = [
        f'    <Output valueReference="{v.vr}" dependencies="{" ".join(str(vr[d]) for d in v.depends or ())}"/>'
        for v in variables
        if v.causality == "output"
    ]
    struct += [f'    <ContinuousStateDerivative valueReference="{v.vr}"/>' for v in variables if v.derivative]
    struct += [
        f'    <InitialUnknown valueReference="{v.vr}"/>'
        for v in variables
        if (v.causality == "output" and v.start is None) or v.derivative
    ]
    if z_vr is not None:
        struct.append(f'    <EventIndicator valueReference="{z_vr}"/>')
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            (
                f'<fmiModelDescription fmiVersion="3.0" modelName="{model}" instantiationToken="{{me-{model}}}" '
                'generationTool="cosim tests">'
            ),
            '  <ModelExchange modelIdentifier="me3" needsCompletedIntegratorStep="true"/>',
            *([f"  {experiment}"] if experiment else []),
            "  <ModelVariables>",
            *rows,
            "  </ModelVariables>",
            "  <ModelStructure>",
            *struct,
            "  </ModelStructure>",
            "</fmiModelDescription>",
            "",
        ]
    )


def compile_me(fmi_version: str, out: Path) -> Path:
    """Compile mefmu/me2.c or me3.c into the shared library ``out``."""
    source = HERE / "mefmu" / ("me3.c" if fmi_version.startswith("3") else "me2.c")
    inc = Path(fmpy.__file__).parent / "c-code"
    cmd = [
        "gcc",
        "-std=c99",
        "-D_POSIX_C_SOURCE=200809L",
        "-Wall",
        "-Wextra",
        "-Wpedantic",
        "-Werror",
        "-O2",
        "-fPIC",
        "-shared",
        f"-I{inc}",
        str(source),
        "-o",
        str(out),
        "-lm",
    ]
    if shutil.which("gcc") is None:
        raise RuntimeError("gcc is needed to build the Model Exchange test FMUs")
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {source.name} failed:\n{proc.stderr}")
    return out


def pack_me_fmu(model: str, fmi_version: str, lib: Path, out: Path, experiment: str = "") -> Path:
    """Write the ``.fmu`` of ``model`` with the compiled library ``lib``."""
    fmi3 = fmi_version.startswith("3")
    ident = "me3" if fmi3 else "me2"
    plat = fmpy.platform_tuple if fmi3 else fmpy.platform
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("modelDescription.xml", model_description(model, fmi_version, experiment))
        zf.write(lib, f"binaries/{plat}/{ident}.so")
    return out
