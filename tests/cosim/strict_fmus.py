"""The strict test FMUs: one table per case gives the modelDescription.xml and the C header, then gcc builds them.

Cases modelled on the Modelica Reference FMUs (our own sources in ``strictfmu/``): Dahlquist,
VanDerPol, BouncingBall (state events), Stair (terminates at 9 s), Feedthrough (every type,
arrays), Resource (reads ``resources/y.txt``). Each builds as FMI 2.0 and FMI 3.0 Co-Simulation
with a call-sequence state machine as strict as the standard.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

import fmpy

__all__ = ["CASES", "Var", "build_strict_fmu", "model_description", "vars_header"]

HERE = Path(__file__).parent / "strictfmu"
_FMI2_TYPE = {
    "Float64": "Real",
    "Int32": "Integer",
    "Boolean": "Boolean",
    "Enumeration": "Enumeration",
    "String": "String",
}
_C_TYPE = {
    "Float64": "T_F64",
    "Float32": "T_F32",
    "Int8": "T_I8",
    "UInt8": "T_U8",
    "Int16": "T_I16",
    "UInt16": "T_U16",
    "Int32": "T_I32",
    "UInt32": "T_U32",
    "Int64": "T_I64",
    "UInt64": "T_U64",
    "Boolean": "T_BOOL",
    "Enumeration": "T_ENUM",
    "String": "T_STR",
    "Binary": "T_BIN",
}
_C_FIELD = {
    "Float64": "f64",
    "Float32": "f32",
    "Int8": "i8",
    "UInt8": "u8",
    "Int16": "i16",
    "UInt16": "u16",
    "Int32": "i32",
    "UInt32": "u32",
    "Int64": "i64",
    "UInt64": "u64",
    "Boolean": "b",
}


@dataclass(frozen=True)
class Var:
    """One variable of a case: its FMI 3.0 type name, causality, variability, start, shape."""

    name: str
    type: str
    causality: str
    variability: str
    start: str | None = None
    dims: tuple[int, ...] = ()
    copy_of: str | None = None  # Feedthrough: the input this output copies
    fmi3_only: bool = False

    @property
    def size(self) -> int:
        n = 1
        for d in self.dims:
            n *= d
        return n


def _feedthrough() -> tuple[Var, ...]:
    rows = [
        Var("p_fixed", "Float64", "parameter", "fixed", "1.5"),
        Var("p_tunable", "Float64", "parameter", "tunable", "2.5"),
    ]
    kinds = [
        ("float64_continuous", "Float64", "continuous", "0.25", (), False),
        ("float64_discrete", "Float64", "discrete", "-3.5", (), False),
        ("float32_continuous", "Float32", "continuous", "0.1", (), True),
        ("float32_discrete", "Float32", "discrete", "-0.2", (), True),
        ("int8", "Int8", "discrete", "-7", (), True),
        ("uint8", "UInt8", "discrete", "200", (), True),
        ("int16", "Int16", "discrete", "-300", (), True),
        ("uint16", "UInt16", "discrete", "60000", (), True),
        ("int32", "Int32", "discrete", "-70000", (), False),
        ("uint32", "UInt32", "discrete", "4000000000", (), True),
        ("int64", "Int64", "discrete", "-9007199254740993", (), True),
        ("uint64", "UInt64", "discrete", "9007199254740992", (), True),
        ("boolean", "Boolean", "discrete", "true", (), False),
        ("enumeration", "Enumeration", "discrete", "2", (), False),
        ("string", "String", "discrete", "abc", (), False),
        ("binary", "Binary", "discrete", "0a0b", (), True),
        ("float64_vector", "Float64", "continuous", "1 2 3", (3,), True),
        ("float64_matrix", "Float64", "discrete", "11 12 21 22", (2, 2), True),
        ("int32_vector", "Int32", "discrete", "-1 4", (2,), True),
    ]
    for base, typ, var, start, dims, only3 in kinds:
        rows.append(Var(f"{base}_input", typ, "input", var, start, dims, fmi3_only=only3))
        rows.append(Var(f"{base}_output", typ, "output", var, None, dims, copy_of=f"{base}_input", fmi3_only=only3))
    return tuple(rows)


#: name -> (variables, solver step, stop time, communication step used by the tests)
CASES: dict[str, tuple[tuple[Var, ...], float, float, float]] = {
    "dahlquist": (
        (Var("x", "Float64", "output", "continuous", "1"), Var("k", "Float64", "parameter", "fixed", "1")),
        0.01,
        10.0,
        0.1,
    ),
    "vanderpol": (
        (
            Var("x0", "Float64", "output", "continuous", "2"),
            Var("x1", "Float64", "output", "continuous", "0"),
            Var("mu", "Float64", "parameter", "fixed", "1"),
        ),
        0.001,
        20.0,
        0.01,
    ),
    "bouncingball": (
        (
            Var("h", "Float64", "output", "continuous", "1"),
            Var("v", "Float64", "output", "continuous", "0"),
            Var("resting", "Boolean", "output", "discrete", "false"),
            Var("bounces", "Int32", "output", "discrete", "0"),
            Var("g", "Float64", "parameter", "fixed", "9.81"),
            Var("e", "Float64", "parameter", "tunable", "0.7"),
            Var("v_min", "Float64", "parameter", "fixed", "0.1"),
            Var("violate_event_mode", "Boolean", "parameter", "fixed", "false"),
        ),
        0.001,
        3.0,
        0.01,
    ),
    "stair": ((Var("counter", "Int32", "output", "discrete", "1"),), 0.1, 10.0, 0.1),
    "feedthrough": (_feedthrough(), 0.1, 2.0, 0.1),
    "resource": ((Var("y", "Int32", "output", "discrete", None),), 0.1, 1.0, 0.1),
}
RESOURCE_Y = 97


def _variables(case: str, fmi: int) -> list[tuple[int, Var]]:
    """``(value reference, variable)``: ``time`` is 0, the table's rows follow."""
    rows = [Var("time", "Float64", "independent", "continuous")] + [
        v for v in CASES[case][0] if fmi == 3 or not v.fmi3_only
    ]
    return list(enumerate(rows))


def token(case: str, fmi: int) -> str:
    """The instantiation token: a hash of the case's table (reproducible builds)."""
    text = repr((case, fmi, _variables(case, fmi), CASES[case][1]))
    return "{" + hashlib.sha256(text.encode()).hexdigest()[:32] + "}"


def vars_header(case: str, fmi: int, guid: str | None = None) -> str:
    """The C header of one case: value references, slots, the VARS table, start values."""
    vs = _variables(case, fmi)
    lines = [
        f"/* generated by tests/cosim/strict_fmus.py for case {case}, FMI {fmi}.0: do not edit */",
        f'#define MODEL_GUID "{guid or token(case, fmi)}"',
        f"#define SOLVER_STEP {CASES[case][1]!r}",
        f"#define NVARS {len(vs)}",
    ]
    offset, offsets = 0, {}
    for _vr, v in vs:
        offsets[v.name] = offset
        lines.append(f"#define OFF_{v.name} {offset}")
        offset += v.size
    lines += [f"#define NSLOTS {offset}", "#define TIME_SLOT 0"]
    index = {v.name: i for i, (_vr, v) in enumerate(vs)}
    caus = {"parameter": "C_PARAMETER", "input": "C_INPUT", "output": "C_OUTPUT", "independent": "C_INDEPENDENT"}
    var = {"fixed": "V_FIXED", "tunable": "V_TUNABLE", "discrete": "V_DISCRETE", "continuous": "V_CONTINUOUS"}
    lines.append("static const VarInfo VARS[NVARS] = {")
    for vr, v in vs:
        ctype = _C_TYPE[v.type]
        lines.append(
            f"    {{{vr}, {ctype}, {caus[v.causality]}, {var[v.variability]}, {offsets[v.name]}, {v.size}, "
            f'{index[v.copy_of] if v.copy_of else -1}, "{v.name}"}},'
        )
    lines.append("};")
    lines.append("#define SET_START_VALUES(m) do { \\")
    for _vr, v in vs:
        if v.start is None or v.type == "Binary":
            continue
        if v.type == "String":
            lines.append(f'    snprintf((m)->str[{offsets[v.name]}], STR_LEN, "%s", "{v.start}"); \\')
            continue
        items = v.start.split()
        for j, item in enumerate(items * v.size if len(items) == 1 else items):
            if v.type == "Boolean":
                value = "true" if item == "true" else "false"
            elif v.type in ("Float64", "Float32"):
                value = item if "." in item or "e" in item else item + ".0"
            elif v.type == "UInt64":
                value = f"UINT64_C({item})"
            elif v.type == "Int64":
                value = f"(INT64_C({int(item) + 1}) - 1)" if int(item) < 0 else f"INT64_C({item})"
            else:
                value = item
            field = (
                "i64"
                if v.type == "Enumeration" and fmi == 3
                else "i32"
                if v.type == "Enumeration"
                else _C_FIELD[v.type]
            )
            lines.append(f"    (m)->v[{offsets[v.name] + j}].{field} = {value}; \\")
    lines.append("} while (0)")
    return "\n".join(lines) + "\n"


def _fmi2_var(vr: int, v: Var) -> str:
    typ = _FMI2_TYPE[v.type]
    initial = ""
    if v.causality == "output":
        initial = ' initial="exact"' if v.start is not None else ' initial="calculated"'
    start = f' start="{v.start}"' if v.start is not None and v.causality != "independent" else ""
    decl = ' declaredType="Option"' if v.type == "Enumeration" else ""
    return (
        f'    <ScalarVariable name="{v.name}" valueReference="{vr}" causality="{v.causality}" '
        f'variability="{v.variability}"{initial}><{typ}{decl}{start}/></ScalarVariable>'
    )


def _fmi3_var(vr: int, v: Var, vrs: dict[str, int]) -> str:
    initial = ""
    if v.causality == "output":
        initial = ' initial="exact"' if v.start is not None else ' initial="calculated"'
    start = f' start="{v.start}"' if v.start is not None else ""
    decl = ' declaredType="Option"' if v.type == "Enumeration" else ""
    body = "".join(f'<Dimension start="{d}"/>' for d in v.dims)
    head = f'    <{v.type} name="{v.name}" valueReference="{vr}" causality="{v.causality}" variability="{v.variability}"{initial}{decl}'
    if v.type in ("String", "Binary") and v.start is not None and v.causality != "output":
        return f'{head}><Start value="{v.start}"/></{v.type}>'
    if v.type in ("String", "Binary"):
        start = ""
    return f"{head}{start}>{body}</{v.type}>" if body else f"{head}{start}/>"


def model_description(case: str, fmi: int, guid: str | None = None) -> str:
    """The modelDescription.xml of one case, from the same table as :func:`vars_header`."""
    vs = _variables(case, fmi)
    ident = f"strict_{case}"
    guid = guid or token(case, fmi)
    has_enum = any(v.type == "Enumeration" for _vr, v in vs)
    stop = CASES[case][2]
    if fmi == 2:
        types = (
            (
                '  <TypeDefinitions><SimpleType name="Option"><Enumeration><Item name="One" value="1"/>'
                '<Item name="Two" value="2"/></Enumeration></SimpleType></TypeDefinitions>'
            )
            if has_enum
            else ""
        )
        index = {v.name: i + 1 for i, (_vr, v) in enumerate(vs)}
        outs = [
            f'      <Unknown index="{index[v.name]}" dependencies="{index[v.copy_of] if v.copy_of else ""}"/>'
            for _vr, v in vs
            if v.causality == "output"
        ]
        return "\n".join(
            [
                '<?xml version="1.0" encoding="UTF-8"?>',
                f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" guid="{guid}" '
                'variableNamingConvention="structured" numberOfEventIndicators="0" generationTool="cosim tests">',
                f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true"/>',
                types,
                f'  <DefaultExperiment startTime="0" stopTime="{stop}" stepSize="{CASES[case][3]}"/>',
                "  <ModelVariables>",
                *(_fmi2_var(vr, v) for vr, v in vs),
                "  </ModelVariables>",
                "  <ModelStructure>",
                "    <Outputs>",
                *outs,
                "    </Outputs>",
                "  </ModelStructure>",
                "</fmiModelDescription>",
                "",
            ]
        )
    vrs = {v.name: vr for vr, v in vs}
    types = (
        (
            '  <TypeDefinitions><EnumerationType name="Option"><Item name="One" value="1"/>'
            '<Item name="Two" value="2"/></EnumerationType></TypeDefinitions>'
        )
        if has_enum
        else ""
    )
    outs = [
        f'    <Output valueReference="{vr}" dependencies="{vrs[v.copy_of] if v.copy_of else ""}"/>'
        for vr, v in vs
        if v.causality == "output"
    ]
    return "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="3.0" modelName="{ident}" instantiationToken="{guid}" '
            'variableNamingConvention="structured" generationTool="cosim tests">',
            f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true" '
            'hasEventMode="false" mightReturnEarlyFromDoStep="false"/>',
            types,
            f'  <DefaultExperiment startTime="0" stopTime="{stop}" stepSize="{CASES[case][3]}"/>',
            "  <ModelVariables>",
            *(_fmi3_var(vr, v, vrs) for vr, v in vs),
            "  </ModelVariables>",
            "  <ModelStructure>",
            *outs,
            "  </ModelStructure>",
            "</fmiModelDescription>",
            "",
        ]
    )


def build_strict_fmu(case: str, fmi: int, out_dir: Path, binary_guid: str | None = None) -> Path:
    """Compile one case for FMI ``fmi`` (2 or 3) and pack it as ``out_dir/strict_<case>-fmi<fmi>.fmu``.

    ``binary_guid`` compiles another token into the binary than the XML declares (a broken FMU).
    """
    if shutil.which("gcc") is None:
        raise RuntimeError("gcc is needed to build the strict test FMUs")
    ident = f"strict_{case}"
    tag = f"{ident}-fmi{fmi}" + ("-badguid" if binary_guid else "")
    work = out_dir / tag
    work.mkdir(parents=True, exist_ok=True)
    (work / "vars.h").write_text(vars_header(case, fmi, binary_guid), encoding="utf-8")
    lib = work / f"{ident}.so"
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
        f"-I{work}",
        f"-I{HERE}",
        f"-I{inc}",
        str(HERE / f"fmi{fmi}.c"),
        str(HERE / "strict.c"),
        str(HERE / "cases" / f"{case}.c"),
        "-o",
        str(lib),
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the strict FMU {tag} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    plat = fmpy.platform_tuple if fmi == 3 else fmpy.platform
    path = out_dir / f"{tag}.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", model_description(case, fmi))
        zf.write(lib, f"binaries/{plat}/{ident}.so")
        if case == "resource":
            zf.writestr("resources/y.txt", f"{RESOURCE_Y}\n")
    return path
