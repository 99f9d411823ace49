"""FMU contracts: one variable table per FMU, from which modelDescription.xml and the C headers come.

A contract lists the FMU's variables once (name, type, causality, variability, start, unit,
range).  From it we render the ``modelDescription.xml`` (FMI 2.0, and FMI 3.0 with its
``buildDescription.xml``), the C ``ModelData`` struct with the
value-reference enum and the variable table that the shared FMI code uses to get and set
values, and the instantiation token (a hash of the table: reproducible builds).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

__all__ = ["Var", "Internal", "Contract", "OspGroup", "OSP_PORTS", "OSP_MODEL_DESCRIPTION", "UNITS", "c_identifier"]

#: SI unit definitions used by our contracts: name -> base-unit exponents.
UNITS = {
    "m": {"m": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "J": {"kg": 1, "m": 2, "s": -2},
    "1/s": {"s": -1},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
}

_TYPES = {"Real": ("double", 0), "Integer": ("int", 1), "Boolean": ("int", 2)}
#: FMI 3.0 type of each contract type (the C storage, ``_TYPES``, is the same).
_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_CAUSALITY = ("parameter", "input", "output", "local")
#: FMI structured naming without the indices: C identifiers joined by dots (``p.e``).
_STRUCTURED_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


@dataclass(frozen=True)
class Var:
    """One scalar or array variable of an FMU contract.

    ``size`` is 0 for a scalar, ``n`` for a vector (scalars ``name[1]`` .. ``name[n]``) or a
    tuple of dimensions for a matrix or higher array, stored row-major (C order):
    ``size=(3, 6)`` gives ``name[1,1]``, ``name[1,2]`` .. ``name[3,6]`` (FMI 2.0 structured
    naming, 1-based) and the C field ``double name[3][6]``.  Start values of an array are one
    value for every element, a flat sequence in row-major order, or a nested sequence of the
    array's shape.

    ``unit`` is one unit name for every element, or a tuple of one per element (row-major, ``None``
    for an element without one): a wrench ``[F_x F_y tau_z]`` is ``("N", "N", "N.m")``. Both our
    FMI 2.0 and FMI 3.0 descriptions declare every element as a scalar variable of its own
    (:meth:`Contract.model_description_fmi3`), so each carries its own unit attribute; an FMI 3.0
    array variable could carry only one.

    Examples
    --------
    >>> w = Var("u", "Real", "output", "wrench [F_x F_y tau_z]", unit=("N", "N", "N.m"), size=3)
    >>> [w.element_unit(i) for i in range(w.count)]
    ['N', 'N', 'N.m']
    """

    name: str
    type: str  # "Real", "Integer" or "Boolean"
    causality: str  # "parameter", "input", "output", "local"
    description: str
    start: object = None  # scalar, or a sequence for arrays
    unit: str | tuple[str | None, ...] | None = None
    size: int | tuple = 0  # 0: scalar; n: vector; (rows, cols, ...): row-major array
    min: float | None = None
    max: float | None = None
    positive: bool = False  # strictly greater than 0 (checked by the FMU)
    variability: str | None = None  # default from causality

    def __post_init__(self):
        if not _STRUCTURED_NAME.fullmatch(self.name):
            raise ValueError(
                f"{self.name!r}: a variable name is C identifiers joined by dots (FMI structured naming:"
                " 'F_max', 'p.e'), its indices come from size"
            )
        if self.type not in _TYPES:
            raise ValueError(f"{self.name}: type must be one of {list(_TYPES)}")
        if self.causality not in _CAUSALITY:
            raise ValueError(f"{self.name}: causality must be one of {_CAUSALITY}")
        dims = self.size if isinstance(self.size, tuple) else ((self.size,) if self.size else ())
        if any(not isinstance(d, int) or d < 1 for d in dims) or self.size == ():
            raise ValueError(f"{self.name}: size must be 0, a positive int or a tuple of them, not {self.size!r}")
        if isinstance(self.unit, tuple) and len(self.unit) != self.count:
            raise ValueError(f"{self.name}: {self.count} units expected (one per element), got {len(self.unit)}")
        for u in self.unit if isinstance(self.unit, tuple) else (self.unit,):
            if u is not None and u not in UNITS:
                raise ValueError(f"{self.name}: unit {u!r} not in UNITS")

    @property
    def c_name(self) -> str:
        """The field of ``ModelData`` that holds this variable: the name, its dots as underscores
        (FMI structured names such as a bond-graph port's ``p.e`` are not C identifiers).

        Examples
        --------
        >>> Var("p.e", "Real", "input", "port effort", size=3).c_name
        'p_e'
        """
        return self.name.replace(".", "_")

    @property
    def shape(self) -> tuple:
        """Dimensions: () for a scalar, (n,) for a vector, (rows, cols) for a matrix."""
        if isinstance(self.size, tuple):
            return self.size
        return (self.size,) if self.size else ()

    @property
    def count(self) -> int:
        """Number of scalar elements."""
        return math.prod(self.shape)

    def indices(self):
        """The 1-based index tuple of every element, in row-major (value-reference) order."""
        return list(itertools.product(*(range(1, d + 1) for d in self.shape)))

    @property
    def var_variability(self) -> str:
        if self.variability:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    def starts(self):
        """Start value of each scalar element, row-major (None for calculated outputs)."""
        n = self.count
        if self.start is None:
            return [None] * n
        if isinstance(self.start, (list, tuple)):
            values = _flatten(self.start, self.shape, self.name)
            if len(values) != n:
                raise ValueError(f"{self.name}: {n} start values expected, got {len(values)}")
            return values
        return [self.start] * n

    def element_unit(self, i: int) -> str | None:
        """The unit of element ``i`` (flat row-major index), or None."""
        return self.unit[i] if isinstance(self.unit, tuple) else self.unit

    def units(self) -> set[str]:
        """The unit names this variable's elements use."""
        return {u for i in range(self.count) if (u := self.element_unit(i))}

    def scalar_names(self):
        """FMI names of the elements: ``x``, ``x[2]`` or ``A[1,2]`` (1-based, row-major)."""
        if not self.shape:
            return [self.name]
        return [f"{self.name}[{','.join(map(str, idx))}]" for idx in self.indices()]

    def c_element(self, i: int) -> str:
        """The C lvalue of element ``i`` (flat row-major index) of this field of ModelData."""
        if not self.shape:
            return self.c_name
        return self.c_name + "".join(f"[{k - 1}]" for k in self.indices()[i])

    def element_description(self, i: int) -> str:
        if not self.shape:
            return self.description
        idx = self.indices()[i]
        if len(idx) == 1:
            return f"{self.description} (element {idx[0]})"
        if len(idx) == 2:
            return f"{self.description} (row {idx[0]}, column {idx[1]})"
        return f"{self.description} (element [{','.join(map(str, idx))}])"


@dataclass(frozen=True)
class Internal:
    """A field of the model's state struct that is not an FMI variable."""

    name: str
    ctype: str = "double"
    size: int = 0
    description: str = ""


#: The OSP-IS port kinds we declare: kind -> ((effort group, its unit), (flow group, its unit)).
OSP_PORTS = {
    "LinearMechanicalPort": (("Force", "N"), ("LinearVelocity", "m/s")),
    "AngularMechanicalPort": (("Torque", "N.m"), ("AngularVelocity", "rad/s")),
}
#: Where an FMU of ours carries its OSP model description (FMI's ``extra/`` folder, named by the
#: OSP's reverse domain).  libcosim reads it *beside* the FMU, as ``<modelName>_OspModelDescription.xml``
#: (:meth:`Contract.osp_file_name`): the build writes that copy too.
OSP_MODEL_DESCRIPTION = "extra/com.opensimulationplatform/OspModelDescription.xml"
_OSP_NAMESPACE = "https://open-simulation-platform.com/OspModelDescription/1.0.0"


@dataclass(frozen=True)
class OspGroup:
    """A power port of an FMU as an OSP-IS variable group: an effort and a flow vector.

    ``effort`` and ``flow`` name two Real variables of the contract (vectors of the same size, at
    most 3, or scalars) with opposite causalities, one input and one output: a
    ``LinearMechanicalPort`` pairs a ``Force`` (unit N) with a ``LinearVelocity`` (m/s), an
    ``AngularMechanicalPort`` a ``Torque`` (N.m) with an ``AngularVelocity`` (rad/s).  Their
    product is the power through the port; the OSP's tools connect two such ports as one.

    Examples
    --------
    >>> OspGroup("tip", effort="p.e", flow="p.f").subgroups()
    (('Force', 'tip_force', 'p.e', 'N'), ('LinearVelocity', 'tip_linear_velocity', 'p.f', 'm/s'))
    """

    name: str
    effort: str
    flow: str
    kind: str = "LinearMechanicalPort"

    def subgroups(self) -> tuple:
        """``(element, group name, variable, unit)`` of the effort and of the flow group."""
        if self.kind not in OSP_PORTS:
            raise ValueError(f"OSP group {self.name!r}: kind {self.kind!r} is not one of {sorted(OSP_PORTS)}")
        return tuple(
            (element, f"{self.name}_{_snake(element)}", var, unit)
            for (element, unit), var in zip(OSP_PORTS[self.kind], (self.effort, self.flow))
        )


def _snake(name: str) -> str:
    """``LinearVelocity`` -> ``linear_velocity``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


@dataclass(frozen=True)
class Contract:
    """Everything an FMU exposes, in one table."""

    model_identifier: str
    model_name: str
    description: str
    variables: tuple
    internals: tuple = ()
    #: preprocessor constants written into ``model_variables.h`` (``#define NAME value``): an
    #: int or float, or a tuple of them (a brace initializer).  They let one C source serve
    #: several contracts (array sizes, row maps) without per-FMU compile flags.
    constants: tuple = ()  # ((name, value), ...)
    #: input variables every output depends on directly (direct feedthrough: the shared FMI
    #: layer then refreshes the outputs through ``model_outputs`` when an input changed in step
    #: mode too); empty: outputs are values at the end of the last step.
    feedthrough: tuple = ()
    step_size: float = 1e-3
    stop_time: float = 10.0
    log_categories: tuple = (
        ("logEvents", "Events and mode changes"),
        ("logStatusWarning", "Warnings"),
        ("logStatusError", "Errors"),
        ("logAll", "Everything"),
    )
    extra: dict = field(default_factory=dict)
    #: the FMU's power ports as OSP-IS variable groups (:class:`OspGroup`): the build writes them
    #: into an ``OspModelDescription.xml`` (:meth:`osp_model_description`); empty: none is written.
    osp: tuple = ()

    def __post_init__(self):
        problems = []
        seen: dict[str, str] = {}
        for name in [v.c_name for v in self.variables] + [i.name for i in self.internals]:
            if name in seen:
                problems.append(f"two fields of ModelData are named {name!r} (a dot in a name becomes '_')")
            seen[name] = name
        problems += self._osp_problems()
        if problems:
            raise ValueError(f"contract {self.model_identifier}: " + "; ".join(problems))

    def _osp_problems(self) -> list[str]:
        """What is wrong with the OSP groups (every problem, each naming the group and variable)."""
        problems, names = [], set()
        by_name = {v.name: v for v in self.variables}
        for group in self.osp:
            try:
                subgroups = group.subgroups()
            except ValueError as exc:
                problems.append(str(exc))
                subgroups = ()
            for gname in (group.name, *(s[1] for s in subgroups)):
                if gname in names:
                    problems.append(f"OSP group name {gname!r} is used twice")
                names.add(gname)
            found = []
            for element, _, ref, unit in subgroups:
                var = by_name.get(ref)
                if var is None:
                    problems.append(f"OSP group {group.name!r}: {element} variable {ref!r} is not in the contract")
                    continue
                if var.type != "Real" or var.causality not in ("input", "output"):
                    problems.append(
                        f"OSP group {group.name!r}: {element} variable {ref!r} must be a Real input or output,"
                        f" not a {var.type} {var.causality}"
                    )
                if {var.element_unit(i) for i in range(var.count)} != {unit}:
                    problems.append(
                        f"OSP group {group.name!r}: {element} variable {ref!r} has unit {var.unit!r}, {unit!r} expected"
                    )
                if not 1 <= var.count <= 3 or len(var.shape) > 1:
                    problems.append(
                        f"OSP group {group.name!r}: {element} variable {ref!r} must be a scalar or a vector"
                        f" of at most 3, not of shape {var.shape}"
                    )
                found.append(var)
            if len(found) == 2:
                effort, flow = found
                if effort.count != flow.count:
                    problems.append(
                        f"OSP group {group.name!r}: {effort.name!r} has {effort.count} elements,"
                        f" {flow.name!r} {flow.count}"
                    )
                if {effort.causality, flow.causality} != {"input", "output"}:
                    problems.append(
                        f"OSP group {group.name!r}: {effort.name!r} and {flow.name!r} must be one input and"
                        f" one output, not {effort.causality} and {flow.causality}"
                    )
        return problems

    def scalars(self):
        """(value reference, Var, element index, scalar name) for every scalar, in VR order."""
        out, vr = [], 0
        for var in self.variables:
            for i, name in enumerate(var.scalar_names()):
                out.append((vr, var, i, name))
                vr += 1
        return out

    def token(self) -> str:
        """Instantiation token: a hash of the table (stable across builds)."""
        rows = (
            [
                [
                    v.name,
                    v.type,
                    v.causality,
                    v.var_variability,
                    v.size,
                    v.unit,
                    json.dumps(v.start),
                    v.min,
                    v.max,
                    v.positive,
                ]
                for v in self.variables
            ]
            + [[i.name, i.ctype, i.size] for i in self.internals]
            + [[name, json.dumps(value)] for name, value in self.constants]
        )
        if self.feedthrough:  # (absent otherwise: the other FMUs' tokens are unchanged)
            rows.append(["feedthrough", *self.feedthrough])
        digest = hashlib.sha256(json.dumps([self.model_identifier, rows]).encode()).hexdigest()
        return "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"

    # ------------------------------------------------------------------ XML
    def model_description(self, source_files=()) -> str:
        """The FMI 2.0 Co-Simulation ``modelDescription.xml``."""
        units = sorted(set().union(*(v.units() for v in self.variables)))
        lines = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            "<fmiModelDescription",
            '  fmiVersion="2.0"',
            f"  modelName={quoteattr(self.model_name)}",
            f'  guid="{self.token()}"',
            f"  description={quoteattr(self.description)}",
            '  generationTool="slungload fmus.contract"',
            '  variableNamingConvention="structured"',
            '  numberOfEventIndicators="0">',
            "  <CoSimulation",
            f'    modelIdentifier="{self.model_identifier}"',
            '    canHandleVariableCommunicationStepSize="true"',
            '    canGetAndSetFMUstate="true"',
            '    canSerializeFMUstate="true"',
            '    providesDirectionalDerivative="false">',
        ]
        if source_files:
            lines.append("    <SourceFiles>")
            lines += [f'      <File name="{f}"/>' for f in source_files]
            lines.append("    </SourceFiles>")
        lines.append("  </CoSimulation>")
        if units:
            lines += _unit_definitions(units)
        lines += self._categories_and_experiment()
        lines.append("  <ModelVariables>")
        index = {}
        for vr, var, i, name in self.scalars():
            index[name] = len(index) + 1
            attrs, type_attrs = _scalar_attributes(vr, var, i, name)
            lines.append(f"    <ScalarVariable {' '.join(attrs)}>")
            lines.append(f"      <{var.type} {' '.join(type_attrs)}/>".replace("  />", " />"))
            lines.append("    </ScalarVariable>")
        lines.append("  </ModelVariables>")
        lines.append("  <ModelStructure>")
        outputs = [name for _, var, _, name in self.scalars() if var.causality == "output"]
        if outputs:
            # Co-Simulation outputs are values at the end of the last step: they do not
            # depend directly on the inputs set since (no direct feedthrough), unless the
            # contract lists the inputs they depend on.
            deps = " ".join(str(index[n]) for _, var, _, n in self.scalars() if var.name in self.feedthrough)
            lines.append("    <Outputs>")
            lines += [f'      <Unknown index="{index[n]}" dependencies="{deps}"/>' for n in outputs]
            lines.append("    </Outputs>")
            lines.append("    <InitialUnknowns>")
            lines += [f'      <Unknown index="{index[n]}"/>' for n in outputs]
            lines.append("    </InitialUnknowns>")
        lines.append("  </ModelStructure>")
        lines.append("</fmiModelDescription>")
        return "\n".join(lines) + "\n"

    def _categories_and_experiment(self) -> list[str]:
        """``<LogCategories>`` and ``<DefaultExperiment>``, alike in FMI 2.0 and 3.0."""
        lines = ["  <LogCategories>"]
        lines += [f'    <Category name="{n}" description={quoteattr(d)}/>' for n, d in self.log_categories]
        lines.append("  </LogCategories>")
        lines.append(
            f'  <DefaultExperiment startTime="0.0" stopTime="{self.stop_time!r}" stepSize="{self.step_size!r}"/>'
        )
        return lines

    def time_value_reference(self) -> int:
        """FMI 3.0's independent variable ``time``: the value reference after the table's last."""
        return len(self.scalars())

    def model_description_fmi3(self) -> str:
        """The FMI 3.0 Co-Simulation ``modelDescription.xml``, from the same table.

        Every variable stays a scalar with the FMI 2.0 build's name and value reference
        (``Real``, ``Integer``, ``Boolean`` become ``Float64``, ``Int32``, ``Boolean``); the
        independent variable ``time`` (unit s) takes :meth:`time_value_reference`. The
        instantiation token is :meth:`token`. No event mode, no intermediate update, no early
        return. The sources are listed in ``sources/buildDescription.xml``
        (:meth:`build_description_fmi3`), as FMI 3.0 wants.
        """
        if any(v.name == "time" for v in self.variables):
            raise ValueError(f"{self.model_identifier}: 'time' is FMI 3.0's independent variable")
        units = sorted(set().union({"s"}, *(v.units() for v in self.variables)))
        lines = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            "<fmiModelDescription",
            '  fmiVersion="3.0"',
            f"  modelName={quoteattr(self.model_name)}",
            f'  instantiationToken="{self.token()}"',
            f"  description={quoteattr(self.description)}",
            '  generationTool="slungload fmus.contract"',
            '  variableNamingConvention="structured">',
            "  <CoSimulation",
            f'    modelIdentifier="{self.model_identifier}"',
            '    canGetAndSetFMUState="true"',
            '    canSerializeFMUState="true"',
            '    canHandleVariableCommunicationStepSize="true"',
            '    hasEventMode="false"/>',
        ]
        lines += _unit_definitions(units)  # never empty: time's "s" is in it
        lines += self._categories_and_experiment()
        lines.append("  <ModelVariables>")
        lines.append(
            f'    <Float64 name="time" valueReference="{self.time_value_reference()}" '
            'causality="independent" variability="continuous" unit="s" '
            'description="Simulation time"/>'
        )
        for vr, var, i, name in self.scalars():
            attrs, type_attrs = _scalar_attributes(vr, var, i, name)  # FMI 3.0: all on one element
            lines.append(f"    <{_FMI3_TYPES[var.type]} {' '.join(attrs + type_attrs)}/>")
        lines.append("  </ModelVariables>")
        lines.append("  <ModelStructure>")
        outputs = [vr for vr, var, _, _ in self.scalars() if var.causality == "output"]
        # as in FMI 2.0: outputs are values at the end of the last step (no feedthrough),
        # unless the contract lists the inputs they depend on
        deps = " ".join(str(vr) for vr, var, _, _ in self.scalars() if var.name in self.feedthrough)
        lines += [f'    <Output valueReference="{vr}" dependencies="{deps}"/>' for vr in outputs]
        lines += [f'    <InitialUnknown valueReference="{vr}"/>' for vr in outputs]
        lines.append("  </ModelStructure>")
        lines.append("</fmiModelDescription>")
        return "\n".join(lines) + "\n"

    def build_description_fmi3(self, source_files, defines=()) -> str:
        """FMI 3.0's ``sources/buildDescription.xml``: the C99 sources that make the binary.

        ``defines`` are ``(name, value)`` preprocessor definitions the sources need.
        """
        lines = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            '<fmiBuildDescription fmiVersion="3.0">',
            f'  <BuildConfiguration modelIdentifier="{self.model_identifier}">',
            '    <SourceFileSet language="C99">',
        ]
        lines += [f"      <SourceFile name={quoteattr(f)}/>" for f in source_files]
        lines += [f"      <PreprocessorDefinition name={quoteattr(n)} value={quoteattr(v)}/>" for n, v in defines]
        lines += [
            "    </SourceFileSet>",
            '    <Library name="m" external="true" description="the C math library"/>',
            "  </BuildConfiguration>",
            "</fmiBuildDescription>",
        ]
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ OSP
    def osp_file_name(self) -> str:
        """The name libcosim looks for beside the FMU: ``<modelName>_OspModelDescription.xml``.

        Examples
        --------
        >>> Contract("m", "slungload.m", "", ()).osp_file_name()
        'slungload.m_OspModelDescription.xml'
        """
        return f"{self.model_name}_OspModelDescription.xml"

    def osp_model_description(self) -> str | None:
        """The OSP-IS ``OspModelDescription.xml`` of the contract's :attr:`osp` groups (schema
        version 1.0.0; each scalar with its unit, the units defined as in modelDescription.xml),
        or ``None`` when the contract declares none.

        Examples
        --------
        >>> c = Contract("m", "m", "", (Var("F", "Real", "input", "force", 0.0, "N"),
        ...     Var("v", "Real", "output", "velocity", unit="m/s")), osp=(OspGroup("port", "F", "v"),))
        >>> print(c.osp_model_description().splitlines()[7])
            <LinearMechanicalPort name="port">
        """
        if not self.osp:
            return None
        by_name = {v.name: v for v in self.variables}
        units = sorted({unit for g in self.osp for *_, unit in g.subgroups()})
        lines = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<OspModelDescription xmlns="{_OSP_NAMESPACE}" version="1.0">',
            *_unit_definitions(units),
            "  <VariableGroups>",
        ]
        # the schema orders the group elements by kind (a sequence), so they are written so
        for kind in OSP_PORTS:
            for group in (g for g in self.osp if g.kind == kind):
                lines.append(f"    <{kind} name={quoteattr(group.name)}>")
                for element, gname, ref, unit in group.subgroups():
                    lines.append(f"      <{element} name={quoteattr(gname)}>")
                    lines += [
                        f"        <Variable ref={quoteattr(n)} unit={quoteattr(unit)}/>"
                        for n in by_name[ref].scalar_names()
                    ]
                    lines.append(f"      </{element}>")
                lines.append(f"    </{kind}>")
        lines += ["  </VariableGroups>", "</OspModelDescription>"]
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------ C
    def c_header(self) -> str:
        """``model_variables.h``: ModelData struct, VR enum, variable table, token."""
        guard = f"{self.model_identifier.upper()}_VARIABLES_H"
        out = [
            f"/* Generated by fmus.contract from the {self.model_identifier} contract. */",
            "/* DO NOT EDIT: it is rendered at build time from the contract table. */",
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            "#include <math.h>",
            "#include <stddef.h>",
            '#include "fmu_variables.h"',
            "",
            f'#define MODEL_IDENTIFIER "{self.model_identifier}"',
            f'#define MODEL_TOKEN "{self.token()}"',
            "",
        ]
        for name, value in self.constants:
            out.append(f"#define {name} {_cconst(value)}")
        if self.feedthrough:
            out.append("#define MODEL_FEEDTHROUGH 1 /* outputs depend directly on inputs */")
        if self.constants or self.feedthrough:
            out.append("")
        out.append("typedef struct {")
        for var in self.variables:
            ctype = _TYPES[var.type][0]
            dim = "".join(f"[{d}]" for d in var.shape)
            out.append(f"    {ctype} {var.c_name}{dim}; /* {var.causality}: {var.description} */")
        for it in self.internals:
            dim = f"[{it.size}]" if it.size else ""
            out.append(f"    {it.ctype} {it.name}{dim}; /* internal: {it.description} */")
        out += ["} ModelData;", "", "enum {"]
        scal = self.scalars()
        for vr, _, _, name in scal:
            out.append(f"    VR_{c_identifier(name)} = {vr},")
        out += [
            f"    MODEL_N_VARIABLES = {len(scal)}",
            "};",
            "",
            "extern const VariableInfo MODEL_VARIABLES[MODEL_N_VARIABLES];",
            "void model_variables_defaults(ModelData *m);",
            "",
            f"#endif /* {guard} */",
            "",
        ]
        return "\n".join(out)

    def c_source(self) -> str:
        """``model_variables.c``: the variable table and the start values."""
        out = [
            f"/* Generated by fmus.contract from the {self.model_identifier} contract. */",
            "/* DO NOT EDIT: it is rendered at build time from the contract table. */",
            '#include "model_variables.h"',
            "",
            "const VariableInfo MODEL_VARIABLES[MODEL_N_VARIABLES] = {",
        ]
        for vr, var, i, name in self.scalars():
            kind = ["VAR_REAL", "VAR_INTEGER", "VAR_BOOLEAN"][_TYPES[var.type][1]]
            elem = f"sizeof({_TYPES[var.type][0]}) * {i}"
            lo = _cnum(var.min, -math.inf)
            hi = _cnum(var.max, math.inf)
            caus = "CAUS_" + var.causality.upper()
            tunable = 1 if var.var_variability == "tunable" else 0
            out.append(
                f'    {{"{name}", {vr}, {kind}, {caus}, {tunable}, '
                f"offsetof(ModelData, {var.c_name}) + {elem}, {lo}, {hi}, "
                f"{1 if var.positive else 0}}},"
            )
        out += ["};", "", "void model_variables_defaults(ModelData *m)", "{"]
        for var in self.variables:
            for i, start in enumerate(var.starts()):
                if start is None:
                    continue
                target = f"m->{var.c_element(i)}"
                value = str(int(bool(start))) if var.type == "Boolean" else _fmt(start, var.type)
                out.append(f"    {target} = {value};")
        out += ["}", ""]
        return "\n".join(out)


def c_identifier(name: str) -> str:
    """The C identifier of a scalar name in the value-reference enum (``VR_`` + this).

    Examples
    --------
    >>> c_identifier("A[2,3]"), c_identifier("q[1]"), c_identifier("F_max"), c_identifier("p.e[1]")
    ('A_2_3', 'q_1', 'F_max', 'p_e_1')
    """
    return name.replace(".", "_").replace("[", "_").replace(",", "_").replace("]", "")


def _flatten(values, shape, name):
    """Row-major flat list of a flat or nested start sequence (nesting must match ``shape``)."""
    if not any(isinstance(v, (list, tuple)) for v in values):
        return list(values)
    if len(values) != shape[0]:
        raise ValueError(f"{name}: {shape[0]} rows of start values expected, got {len(values)}")
    out = []
    for row in values:
        if not isinstance(row, (list, tuple)):
            raise ValueError(f"{name}: start values mix rows and scalars")
        out += _flatten(row, shape[1:], name) if len(shape) > 2 else list(row)
        if len(shape) == 2 and len(row) != shape[1]:
            raise ValueError(f"{name}: rows of {shape[1]} start values expected, got {len(row)}")
    return out


def _cconst(value) -> str:
    if isinstance(value, (list, tuple)):
        return "{" + ", ".join(_cconst(v) for v in value) + "}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"contract constant {value!r}: int, float or a tuple of them expected")
    return str(value) if isinstance(value, int) else repr(float(value))


def _cnum(value, default):
    v = default if value is None else float(value)
    if math.isinf(v):
        return "-HUGE_VAL" if v < 0 else "HUGE_VAL"
    return repr(v)


def _unit_definitions(units) -> list[str]:
    """``<UnitDefinitions>`` of the unit names ``units`` (SI exponents from ``UNITS``), FMI 2.0 and 3.0."""
    lines = ["  <UnitDefinitions>"]
    for u in units:
        exps = " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
        lines.append(f'    <Unit name="{u}"><BaseUnit {exps}/></Unit>')
    lines.append("  </UnitDefinitions>")
    return lines


def _scalar_attributes(vr: int, var: Var, i: int, name: str) -> tuple[list[str], list[str]]:
    """XML attributes of element ``i`` (named ``name``, value reference ``vr``) of ``var``.

    ``(variable, type)``: FMI 2.0 puts the second (start, unit, min, max) on the type element
    inside ``<ScalarVariable>``, FMI 3.0 both on the one typed element.
    """
    start = var.starts()[i]
    attrs = [
        f"name={quoteattr(name)}",
        f'valueReference="{vr}"',
        f'causality="{var.causality}"',
        f'variability="{var.var_variability}"',
    ]
    if var.causality == "output" or (var.causality == "local" and start is None):
        attrs.append('initial="calculated"')
    elif var.causality == "local":
        attrs.append('initial="exact"')
    attrs.append(f"description={quoteattr(var.element_description(i))}")
    type_attrs = []
    if start is not None and var.causality != "output":
        type_attrs.append(f'start="{_fmt(start, var.type)}"')
    unit = var.element_unit(i)
    if var.type == "Real" and unit:
        type_attrs.append(f'unit="{unit}"')
    if var.min is not None:
        type_attrs.append(f'min="{_fmt(var.min, var.type)}"')
    if var.max is not None:
        type_attrs.append(f'max="{_fmt(var.max, var.type)}"')
    return attrs, type_attrs


def _fmt(value, typ: str) -> str:
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Integer":
        return str(int(value))
    return repr(float(value))
