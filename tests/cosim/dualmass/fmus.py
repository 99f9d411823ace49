"""The dual-mass oscillator FMUs (dualmass.c): their variable tables, build, and the exact solution.

The classic coupling benchmark: mass 1 on a wall spring-damper (k1, c1) takes the coupling force F;
mass 2 on a wall spring-damper (k3, c3) takes mass 1's position and velocity and returns
F = k2 (x2 - x1) + c2 (v2 - v1), the force of the coupling spring-damper (k2, c2) between them.
m1 = m2 = 1 kg, k1 = 10, c1 = 0.2, k2 = 10, c2 = 0.5, k3 = 20, c3 = 0.3 (SI); x1(0) = 0, x2(0) = 0.5.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np

__all__ = ["MODELS", "PARAMS", "build_dualmass", "exact", "model_description", "system_matrix"]

HERE = Path(__file__).parent
PARAMS = {"m1": 1.0, "m2": 1.0, "k1": 10.0, "c1": 0.2, "k2": 10.0, "c2": 0.5, "k3": 20.0, "c3": 0.3}
X0 = (0.0, 0.0, 0.5, 0.0)  # x1, v1, x2, v2

# model -> rows (name, value reference, causality, variability, start); the references of dualmass.c
MODELS: dict[str, tuple[tuple[str, int, str, str, str | None], ...]] = {
    "mass1": (
        ("x1", 1, "output", "continuous", None),
        ("v1", 2, "output", "continuous", None),
        ("der(x1)", 3, "local", "continuous", None),
        ("der(v1)", 4, "local", "continuous", None),
        ("F", 5, "input", "continuous", "0"),
        ("m", 6, "parameter", "fixed", "1"),
        ("k", 7, "parameter", "fixed", "10"),
        ("c", 8, "parameter", "fixed", "0.2"),
        ("x0", 9, "parameter", "fixed", "0"),
        ("v0", 10, "parameter", "fixed", "0"),
        ("h_int", 11, "parameter", "fixed", "1e-4"),
    ),
    "mass2": (
        ("x2", 1, "output", "continuous", None),
        ("v2", 2, "output", "continuous", None),
        ("der(x2)", 3, "local", "continuous", None),
        ("der(v2)", 4, "local", "continuous", None),
        ("x1", 5, "input", "continuous", "0"),
        ("v1", 6, "input", "continuous", "0"),
        ("F", 7, "output", "continuous", None),
        ("m", 8, "parameter", "fixed", "1"),
        ("k", 9, "parameter", "fixed", "20"),
        ("c", 10, "parameter", "fixed", "0.3"),
        ("kc", 11, "parameter", "fixed", "10"),
        ("cc", 12, "parameter", "fixed", "0.5"),
        ("x0", 13, "parameter", "fixed", "0.5"),
        ("v0", 14, "parameter", "fixed", "0"),
        ("h_int", 15, "parameter", "fixed", "1e-4"),
    ),
}
# outputs -> the names they depend on (ModelStructure), states first
_DEPENDS = {
    "mass1": {"x1": ("x1",), "v1": ("v1",)},
    "mass2": {"x2": ("x2",), "v2": ("v2",), "F": ("x2", "v2", "x1", "v1")},
}


def model_description(model: str, can_save_state: bool = True) -> str:
    """The FMI 2.0 modelDescription.xml of ``model`` (``mass1`` or ``mass2``), ME and CS."""
    rows = []
    index = {row[0]: k for k, row in enumerate(MODELS[model], start=1)}
    for name, vr, caus, var, start in MODELS[model]:
        attrs = f' start="{start}"' if start is not None else ""
        if name.startswith("der("):
            attrs += f' derivative="{index[name[4:-1]]}"'
        initial = ' initial="calculated"' if caus == "output" or name.startswith("der(") else ""
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}" '
            f'variability="{var}"{initial}><Real{attrs}/></ScalarVariable>'
        )
    deps = _DEPENDS[model]
    outs = [
        f'      <Unknown index="{index[o]}" dependencies="{" ".join(str(index[d]) for d in ds)}"/>'
        for o, ds in deps.items()
    ]
    ders = [f'      <Unknown index="{index[n]}" dependencies=""/>' for n, *_ in MODELS[model] if n.startswith("der(")]
    init = [
        f'      <Unknown index="{index[n]}"/>' for n, _, c, *_ in MODELS[model] if c == "output" or n.startswith("der(")
    ]
    state = str(can_save_state).lower()
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{dualmass-{model}}}" '
            'numberOfEventIndicators="0" generationTool="cosim tests">',
            f'  <ModelExchange modelIdentifier="dualmass" canGetAndSetFMUstate="{state}"/>',
            f'  <CoSimulation modelIdentifier="dualmass" canHandleVariableCommunicationStepSize="true" '
            f'canInterpolateInputs="true" canGetAndSetFMUstate="{state}"/>',
            "  <ModelVariables>",
            *rows,
            "  </ModelVariables>",
            "  <ModelStructure>",
            "    <Outputs>",
            *outs,
            "    </Outputs>",
            "    <Derivatives>",
            *ders,
            "    </Derivatives>",
            "    <InitialUnknowns>",
            *init,
            "    </InitialUnknowns>",
            "  </ModelStructure>",
            "</fmiModelDescription>",
            "",
        ]
    )


def build_dualmass(out: Path, can_save_state: bool = True) -> dict[str, Path]:
    """Compile dualmass.c and pack ``mass1.fmu`` and ``mass2.fmu`` into the folder ``out``."""
    if shutil.which("gcc") is None:
        raise RuntimeError("gcc is needed to build the dual-mass test FMUs")
    out.mkdir(parents=True, exist_ok=True)
    lib = out / "dualmass.so"
    inc = Path(fmpy.__file__).parent / "c-code"
    cmd = ["gcc", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2"]
    cmd += ["-fPIC", "-shared", f"-I{inc}", str(HERE / "dualmass.c"), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling dualmass.c failed:\n{proc.stderr}")
    paths = {}
    for model in MODELS:
        path = out / f"{model}{'' if can_save_state else '-nostate'}.fmu"
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("modelDescription.xml", model_description(model, can_save_state))
            zf.write(lib, f"binaries/{fmpy.platform}/dualmass.so")
        paths[model] = path
    return paths


def system_matrix() -> np.ndarray:
    """``A`` of the coupled system ``d/dt (x1, v1, x2, v2) = A (x1, v1, x2, v2)``."""
    p = PARAMS
    m1, m2, k1, c1, k2, c2, k3, c3 = (p[k] for k in ("m1", "m2", "k1", "c1", "k2", "c2", "k3", "c3"))
    return np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(k1 + k2) / m1, -(c1 + c2) / m1, k2 / m1, c2 / m1],
            [0.0, 0.0, 0.0, 1.0],
            [k2 / m2, c2 / m2, -(k2 + k3) / m2, -(c2 + c3) / m2],
        ]
    )


def exact(t: np.ndarray) -> np.ndarray:
    """The exact ``(x1, v1, x2, v2)`` at the times ``t`` (rows): the eigen-decomposition of the
    linear system (equal to ``scipy.linalg.expm`` to 1e-16 at 0, 1.3 and 10 s, checked).

    Examples
    --------
    >>> abs(exact(np.array([0.0]))[0] - (0.0, 0.0, 0.5, 0.0)).max() < 1e-15
    np.True_
    """
    lam, v = np.linalg.eig(system_matrix())  # four distinct complex eigenvalues (two damped modes)
    c = np.linalg.solve(v, np.asarray(X0, dtype=complex))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    return ((np.exp(np.outer(t, lam)) * c) @ v.T).real
