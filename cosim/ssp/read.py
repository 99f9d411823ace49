"""SSP files read: a ``.ssp`` archive or a ``.ssd`` (with its ``.ssv`` files) parsed, validated and checked."""

from __future__ import annotations

import functools
import shutil
import tempfile
import weakref
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import unquote, urlparse

from cosim import errors

__all__ = [
    "NS",
    "BASE_UNITS",
    "Unit",
    "SspConnector",
    "SspComponent",
    "SspConnection",
    "SspSystem",
    "load_ssp",
    "unit_conversion",
    "fmu_units",
    "KIND_CAUSALITY",
    "TYPES",
    "parse_xml",
    "validate_xml",
]

#: The SSP 1.0 namespaces (SSP 2.0 keeps them) and the OSP annotations libcosim reads.
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
#: The SI base units of ``ssc:BaseUnit`` (and FMI's ``BaseUnit``), in order.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_PSET_TYPE = "application/x-ssp-parameter-set"
_OSP_TYPE = "com.opensimulationplatform"
KIND_CAUSALITY = {
    "input": "input",
    "output": "output",
    "parameter": "parameter",
    "calculatedParameter": "calculatedParameter",
}
#: Connector types (SSP 1.0's Real and Integer, SSP 2.0's Float64, Int32, Int64) -> FMU variable types.
TYPES = {
    "Real": ("Real", "Float64"),
    "Float64": ("Real", "Float64"),
    "Integer": ("Integer", "Int32"),
    "Int32": ("Integer", "Int32"),
    "Int64": ("Int64",),
    "Boolean": ("Boolean",),
}
_OTHERTYPES = (
    "String",
    "Enumeration",
    "Binary",
    "Float32",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "UInt32",
    "UInt64",
    "Clock",
)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _local(el: Any) -> str:
    tag = el.tag if isinstance(el.tag, str) else ""
    ns, _, name = tag[1:].partition("}") if tag.startswith("{") else ("", "", tag)
    prefix = next((p for p, u in NS.items() if u == ns), ns)
    return f"{prefix}:{name}" if prefix else name


# -- XML ------------------------------------------------------------------------------------
def parse_xml(data: bytes, where: str) -> Any:
    """Parse ``data`` with lxml, entities and network access off (no XML bombs, no fetches).

    Raises
    ------
    ScenarioError
        The text is not well-formed XML; the message names ``where`` and the line.
    """
    from lxml import etree

    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False, remove_comments=True
    )
    try:
        return etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise errors.ScenarioError(f"{where}: not well-formed XML: {exc}") from exc


@functools.lru_cache(maxsize=None)
def _schema(name: str) -> Any:
    import fmpy
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema" / name)))


def validate_xml(root: Any, schema: str, where: str) -> list[str]:
    """Problems found by validating ``root`` against fmpy's copy of the SSP 1.0 ``schema``.

    ``schema`` is ``"ssd"`` or ``"ssv"``; files of SSP 2.0 (``version="2.x"``) are not checked
    against a schema (no SSP 2.0 XSD ships with a Python package) but by this module's own checks.

    Examples
    --------
    >>> ns = 'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
    >>> xml = f'<ssv:ParameterSet {ns} version="1.0" name="p"><ssv:Parameters/></ssv:ParameterSet>'
    >>> ok = parse_xml(xml.encode(), "p.ssv")
    >>> validate_xml(ok, "ssv", "p.ssv")
    []
    >>> bad = parse_xml(f'<ssv:ParameterSet {ns} version="1.0"><ssv:Parameters/></ssv:ParameterSet>'.encode(), "p.ssv")
    >>> validate_xml(bad, "ssv", "p.ssv")
    ["p.ssv:1: does not follow the SSP 1.0 schema (SystemStructureParameterValues.xsd): ...is required but missing."]
    """
    version = root.get("version", "")
    if not version.startswith("1."):
        return []
    name = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}[schema]
    validator = _schema(name)
    if validator.validate(root):
        return []
    return [f"{where}:{e.line}: does not follow the SSP 1.0 schema ({name}): {e.message}" for e in validator.error_log]


# -- units ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Unit:
    """A unit as SSP and FMI define it: ``value_SI = factor * value + offset`` in ``exponents``."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0


def _unit_from_xml(el: Any) -> Unit:
    bu = el.find(_q("ssc", "BaseUnit"))
    if bu is None:
        return Unit(el.get("name"), (0,) * len(BASE_UNITS))
    return Unit(
        el.get("name"),
        tuple(int(bu.get(k, "0")) for k in BASE_UNITS),
        float(bu.get("factor", "1")),
        float(bu.get("offset", "0")),
    )


def fmu_units(md: Any) -> dict[str, Unit]:
    """The unit definitions of an FMU's model description (fmpy's), by name."""
    out = {}
    for u in getattr(md, "unitDefinitions", None) or []:
        b = u.baseUnit
        if b is None:
            out[u.name] = Unit(u.name, (0,) * len(BASE_UNITS))
        else:
            out[u.name] = Unit(
                u.name, tuple(int(getattr(b, k, 0) or 0) for k in BASE_UNITS), float(b.factor), float(b.offset)
            )
    return out


def unit_conversion(src: Unit, dst: Unit) -> tuple[float, float]:
    """``(scale, offset)`` with ``value_in_src = scale * value_in_dst + offset`` (our mapping
    convention, ours = scale * vendor + offset, with the source's unit as ours).

    Raises
    ------
    ScenarioError
        The units have different base-unit exponents.

    Examples
    --------
    >>> deg = Unit("deg", (0, 0, 0, 0, 0, 0, 0, 1), 0.017453292519943295)
    >>> rad = Unit("rad", (0, 0, 0, 0, 0, 0, 0, 1))
    >>> s, o = unit_conversion(rad, deg)   # a rad output into a deg input
    >>> abs(s * 180.0 + o - 3.141592653589793) < 1e-15   # 180 deg at the FMU is pi rad on our side
    True
    """
    if src.exponents != dst.exponents:

        def show(u: Unit) -> str:
            return "*".join(f"{b}^{e}" for b, e in zip(BASE_UNITS, u.exponents) if e) or "1"

        raise errors.ScenarioError(
            f"units '{src.name}' ({show(src)}) and '{dst.name}' ({show(dst)}) are not convertible"
        )
    return dst.factor / src.factor, (dst.offset - src.offset) / src.factor


# -- the model of an SSD ----------------------------------------------------------------------
@dataclass
class SspConnector:
    """A connector of a component or of the system."""

    name: str
    kind: str
    type: str | None
    unit: str | None
    line: int = 0


@dataclass
class SspComponent:
    """A component: an FMU with its connectors and the parameter values bound to it."""

    name: str
    fmu: Path
    connectors: dict[str, SspConnector] = field(default_factory=dict)
    parameters: dict[str, tuple[Any, str | None, str]] = field(default_factory=dict)
    step: float | None = None
    line: int = 0


@dataclass
class SspConnection:
    """A connection; ``None`` as an element is the system itself."""

    start_element: str | None
    start_connector: str
    end_element: str | None
    end_connector: str
    factor: float | None = None
    offset: float | None = None
    suppress_unit_conversion: bool = False
    line: int = 0

    def __str__(self) -> str:
        s = f"{self.start_element}.{self.start_connector}" if self.start_element else f"(system).{self.start_connector}"
        e = f"{self.end_element}.{self.end_connector}" if self.end_element else f"(system).{self.end_connector}"
        return f"{s} -> {e}"


@dataclass
class SspSystem:
    """A system read from an SSD: what :func:`build_system` turns into blocks and connections."""

    path: Path
    ssd: str
    name: str
    version: str
    components: dict[str, SspComponent]
    connections: list[SspConnection]
    connectors: dict[str, SspConnector]
    units: dict[str, Unit]
    start_time: float = 0.0
    stop_time: float | None = None
    base_step: float | None = None
    folder: str | None = None  # where an .ssp was extracted (removed when this object goes)

    def where(self, line: int = 0) -> str:
        return f"{self.ssd}:{line}" if line else self.ssd


# -- reading ---------------------------------------------------------------------------------
class _Reader:
    """One SSD (and the SSV files it names), problems collected as it goes."""

    def __init__(self, label: str, read: Any, resolve: Any) -> None:
        self.label = label  # "x.ssp!SystemStructure.ssd" or "x.ssd"
        self.read = read  # relative path -> bytes (or None when missing)
        self.resolve = resolve  # relative path -> Path of an FMU on disk (or None)
        self.problems: list[str] = []
        self.units: dict[str, Unit] = {}

    def at(self, el: Any, what: str = "") -> str:
        return f"{self.label}:{el.sourceline}: {what}" if what else f"{self.label}:{el.sourceline}"

    def unsupported(self, el: Any, what: str) -> None:
        self.problems.append(self.at(el, f"<{_local(el)}>: {what} is not supported"))

    def float_attr(self, el: Any, name: str, default: float | None = None) -> float | None:
        text = el.get(name)
        if text is None:
            return default
        try:
            return float(text)
        except ValueError:
            self.problems.append(self.at(el, f"<{_local(el)}> {name}='{text}': expected a number"))
            return default

    def units_of(self, parent: Any) -> None:
        units = parent.find(_q("ssc", "Units")) if parent is not None else None
        units = units if units is not None else (parent.find(_q("ssd", "Units")) if parent is not None else None)
        for el in units if units is not None else []:
            if _local(el) == "ssc:Unit":
                self.units[el.get("name")] = _unit_from_xml(el)

    def connector(self, el: Any) -> SspConnector:
        kind = el.get("kind", "")
        typ, unit = None, None
        for child in el:
            n = _local(child)
            if n[4:] in TYPES and n.startswith("ssc:"):
                typ, unit = n[4:], child.get("unit")
            elif n[4:] in _OTHERTYPES and n.startswith("ssc:"):
                self.problems.append(
                    self.at(
                        child, f"connector '{el.get('name')}': type {n[4:]} is not supported ({', '.join(TYPES)} are)"
                    )
                )
            elif n == "ssc:Annotations" or n.endswith("Geometry") or n == "ssd:Annotations":
                continue
        if kind not in KIND_CAUSALITY:
            self.problems.append(
                self.at(
                    el,
                    f"connector '{el.get('name')}': kind '{kind}' is not supported "
                    f"(expected one of {', '.join(KIND_CAUSALITY)})",
                )
            )
        return SspConnector(el.get("name", ""), kind, typ, unit, el.sourceline)

    def parameter_set(self, pset: Any, where: str) -> dict[str, tuple[Any, str | None, str]]:
        out: dict[str, tuple[Any, str | None, str]] = {}
        self.units_of(pset)
        params = pset.find(_q("ssv", "Parameters"))
        for p in params if params is not None else []:
            if _local(p) != "ssv:Parameter":
                continue
            name = p.get("name", "")
            here = f"{where}:{p.sourceline}: parameter '{name}'"
            value_el = next((c for c in p if _local(c).startswith("ssv:") and _local(c) != "ssv:Annotations"), None)
            kind = _local(value_el)[4:] if value_el is not None else ""
            # a missing value attribute reads as '' (not a number, an integer or a boolean)
            text: str = value_el.get("value", "") if value_el is not None else ""
            unit = value_el.get("unit") if value_el is not None else None
            if kind in ("Real", "Float64"):
                try:
                    out[name] = (float(text), unit, here)
                except (TypeError, ValueError):
                    self.problems.append(f"{here}: value '{text}' is not a number")
            elif kind in ("Integer", "Int32", "Int64"):
                try:
                    out[name] = (int(text), None, here)
                except (TypeError, ValueError):
                    self.problems.append(f"{here}: value '{text}' is not an integer")
            elif kind == "Boolean":
                if text not in ("true", "false", "1", "0"):
                    self.problems.append(f"{here}: value '{text}' is not a boolean")
                else:
                    out[name] = (text in ("true", "1"), None, here)
            else:
                self.problems.append(
                    f"{here}: type {kind or '(none)'} is not supported "
                    "(Real, Float64, Integer, Int32, Int64 and Boolean are)"
                )
        return out

    def bindings(self, parent: Any, owner: str) -> dict[str, tuple[Any, str | None, str]]:
        out: dict[str, tuple[Any, str | None, str]] = {}
        pbs = parent.find(_q("ssd", "ParameterBindings"))
        for pb in pbs if pbs is not None else []:
            if _local(pb) != "ssd:ParameterBinding":
                continue
            if pb.get("type", _PSET_TYPE) != _PSET_TYPE:
                self.unsupported(pb, f"parameter binding of type '{pb.get('type')}' (only {_PSET_TYPE})")
                continue
            if pb.get("sourceBase", "SSD") != "SSD":
                self.unsupported(pb, "sourceBase='component' (parameter files inside an FMU)")
                continue
            if pb.find(_q("ssd", "ParameterMapping")) is not None:
                self.unsupported(pb, f"{owner}: ParameterMapping (bind the FMU's own names instead)")
                continue
            prefix = pb.get("prefix", "")
            src = pb.get("source")
            inline = pb.find(_q("ssd", "ParameterValues"))
            if src is not None and inline is not None:
                self.problems.append(
                    self.at(pb, f"{owner}: a ParameterBinding has both source and inline ParameterValues")
                )
                continue
            if src is not None:
                data = self.read(src)
                where = f"{self.label} -> {src}"
                if data is None:
                    self.problems.append(self.at(pb, f"{owner}: parameter file '{src}' not found"))
                    continue
                root = parse_xml(data, where)
                self.problems.extend(validate_xml(root, "ssv", where))
                if _local(root) != "ssv:ParameterSet":
                    self.problems.append(f"{where}: root element <{_local(root)}>, expected <ssv:ParameterSet>")
                    continue
                pset, pwhere = root, where
            elif inline is not None:
                pset = inline.find(_q("ssv", "ParameterSet"))
                if pset is None:
                    self.problems.append(self.at(inline, f"{owner}: ParameterValues without an <ssv:ParameterSet>"))
                    continue
                pwhere = self.label
            else:
                self.problems.append(
                    self.at(pb, f"{owner}: a ParameterBinding with neither source nor ParameterValues")
                )
                continue
            for name, v in self.parameter_set(pset, pwhere).items():
                if prefix and not name.startswith(prefix):
                    continue
                out[name[len(prefix) :]] = v  # later bindings override earlier ones
        return out

    def component(self, el: Any) -> SspComponent | None:
        name = el.get("name", "")
        typ = el.get("type", _FMU_TYPE)
        if typ != _FMU_TYPE:
            self.unsupported(el, f"component '{name}' of type '{typ}' (only FMUs, {_FMU_TYPE})")
            return None
        impl = el.get("implementation", "any")
        if impl == "ModelExchange":
            self.unsupported(el, f"component '{name}': implementation='ModelExchange'")
        src = el.get("source", "")
        fmu = self.resolve(src)
        if _relative(src) is None:
            self.problems.append(
                self.at(
                    el,
                    f"component '{name}': source '{src}': expected a relative path "
                    "(inside the .ssp, or beside the .ssd)",
                )
            )
        elif fmu is None:
            self.problems.append(self.at(el, f"component '{name}': FMU '{src}' not found"))
        comp = SspComponent(name, fmu or Path(src), line=el.sourceline)
        conns = el.find(_q("ssd", "Connectors"))
        for c in conns if conns is not None else []:
            if _local(c) == "ssd:Connector":
                con = self.connector(c)
                if con.name in comp.connectors:
                    self.problems.append(self.at(c, f"component '{name}': connector '{con.name}' declared twice"))
                comp.connectors[con.name] = con
        comp.parameters = self.bindings(el, f"component '{name}'")
        comp.step = self.osp_step(el)
        return comp

    def osp_step(self, el: Any) -> float | None:
        ann = el.find(_q("ssd", "Annotations"))
        for a in ann if ann is not None else []:
            if a.get("type") == _OSP_TYPE:
                hint = a.find(_q("osp", "StepSizeHint"))
                if hint is not None:
                    return self.float_attr(hint, "value")
        return None

    def connection(self, el: Any) -> SspConnection:
        c = SspConnection(
            el.get("startElement"),
            el.get("startConnector", ""),
            el.get("endElement"),
            el.get("endConnector", ""),
            suppress_unit_conversion=el.get("suppressUnitConversion", "false") in ("true", "1"),
            line=el.sourceline,
        )
        for child in el:
            n = _local(child)
            if n == "ssc:LinearTransformation":
                c.factor = self.float_attr(child, "factor", 1.0)
                c.offset = self.float_attr(child, "offset", 0.0)
                if c.factor == 0.0:
                    self.problems.append(self.at(child, f"connection {c}: factor 0 is not invertible"))
            elif n in (
                "ssc:BooleanMappingTransformation",
                "ssc:IntegerMappingTransformation",
                "ssc:EnumerationMappingTransformation",
            ):
                self.unsupported(child, f"connection {c}: {n[4:]}")
        return c


def _safe_member(name: str) -> bool:
    p = PurePosixPath(name.replace("\\", "/"))
    return not (p.is_absolute() or ".." in p.parts or (len(name) > 1 and name[1] == ":"))


def _relative(source: str) -> str | None:
    """An SSD ``source`` URI as a relative POSIX path; None for absolute or foreign URIs."""
    u = urlparse(source)
    if u.scheme not in ("", "file") or u.netloc:
        return None
    path = unquote(u.path)
    return path if _safe_member(path) else None


def load_ssp(path: str | Path) -> SspSystem:
    """Read a ``.ssp`` (zip with ``SystemStructure.ssd`` and its resources) or a ``.ssd``.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` archive, or an ``.ssd`` whose files are named relative to its folder.

    The SSD (and each SSV it names) is validated against the SSP 1.0 XSD shipped with fmpy, then
    checked here; every problem is listed at once. An ``.ssp`` is extracted into a temporary
    folder that lives as long as the returned object.

    Raises
    ------
    ScenarioError
        The file is missing or malformed, or uses an SSP feature that is not supported; each
        problem names the file, the line, the element and what was expected.
    """
    path = Path(path)
    if not path.is_file():
        raise errors.ScenarioError(f"{path}: no such file")
    tmp = None
    if path.suffix.lower() == ".ssp":
        try:
            zf = zipfile.ZipFile(path)
        except zipfile.BadZipFile as exc:
            raise errors.ScenarioError(f"{path}: not a zip archive ({exc}); an .ssp is a zip file") from exc
        with zf:
            names = set(zf.namelist())
            bad = [n for n in names if not _safe_member(n)]
            if bad:
                raise errors.ScenarioError(f"{path}: archive entries outside the archive's folder (zip-slip)", bad)
            if "SystemStructure.ssd" not in names:
                raise errors.ScenarioError(
                    f"{path}: no SystemStructure.ssd at the archive's root "
                    f"(it has: {', '.join(sorted(names)) or 'nothing'})"
                )
            tmp = tempfile.mkdtemp(prefix="cosim-ssp-")
            zf.extractall(tmp)
        base = Path(tmp)
        label = f"{path}!SystemStructure.ssd"
        ssd_path = base / "SystemStructure.ssd"
    elif path.suffix.lower() == ".ssd":
        base = path.parent
        label = str(path)
        ssd_path = path
    else:
        raise errors.ScenarioError(f"{path}: expected an .ssp archive or an .ssd file")

    def read(rel: str) -> bytes | None:
        r = _relative(rel)
        f = base / r if r is not None else None
        return f.read_bytes() if f is not None and f.is_file() else None

    def resolve(rel: str) -> Path | None:
        r = _relative(rel)
        f = base / r if r is not None else None
        return f if f is not None and f.is_file() else None

    try:
        ssp = _read(path, label, ssd_path, read, resolve)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    if tmp is not None:
        ssp.folder = tmp
        weakref.finalize(ssp, shutil.rmtree, tmp, True)
    return ssp


def _read(path: Path, label: str, ssd_path: Path, read: Any, resolve: Any) -> SspSystem:
    rd = _Reader(label, read, resolve)
    root = parse_xml(ssd_path.read_bytes(), label)
    problems = validate_xml(root, "ssd", label)
    if _local(root) != "ssd:SystemStructureDescription":
        raise errors.ScenarioError(f"{label}: root element <{_local(root)}>, expected <ssd:SystemStructureDescription>")
    version = root.get("version", "")
    if version.split(".")[0] not in ("1", "2"):
        problems.append(f"{label}:{root.sourceline}: version '{version}': expected SSP 1.x or 2.x")
    rd.units_of(root)
    system = root.find(_q("ssd", "System"))
    if system is None:
        raise errors.ScenarioError(f"{label}: no <ssd:System>", problems)
    comps: dict[str, SspComponent] = {}
    elements = system.find(_q("ssd", "Elements"))
    for el in elements if elements is not None else []:
        n = _local(el)
        if n == "ssd:Component":
            comp = rd.component(el)
            if comp is None:
                continue
            if comp.name in comps:
                rd.problems.append(rd.at(el, f"component '{comp.name}' declared twice"))
            if not comp.name or "." in comp.name:
                rd.problems.append(
                    rd.at(
                        el,
                        f"component name '{comp.name}': expected a non-empty name without '.' "
                        "(it becomes the block name in 'block.port')",
                    )
                )
            comps[comp.name] = comp
        elif n == "ssd:System":
            rd.unsupported(el, f"nested system '{el.get('name')}'")
        elif n == "ssd:SignalDictionaryReference":
            rd.unsupported(el, f"signal dictionary reference '{el.get('name')}'")
    if system.find(_q("ssd", "SignalDictionaries")) is not None:
        rd.unsupported(system.find(_q("ssd", "SignalDictionaries")), "signal dictionaries")
    sys_connectors: dict[str, SspConnector] = {}
    conns_el = system.find(_q("ssd", "Connectors"))
    for c in conns_el if conns_el is not None else []:
        if _local(c) == "ssd:Connector":
            con = rd.connector(c)
            sys_connectors[con.name] = con
    # system-level bindings: names "component.variable" (SSP's dotted names into the elements)
    for name, value in rd.bindings(system, f"system '{system.get('name')}'").items():
        elem, dot, var = name.partition(".")
        if dot and elem in comps:
            comps[elem].parameters[var] = value
        else:
            rd.problems.append(
                f"{value[2]}: a system-level parameter must be named 'component.variable' "
                f"of a component ({', '.join(comps) or 'none'})"
            )
    connections = []
    cons = system.find(_q("ssd", "Connections"))
    for c in cons if cons is not None else []:
        if _local(c) == "ssd:Connection":
            connections.append(rd.connection(c))
    start, stop, base_step = 0.0, None, None
    de = root.find(_q("ssd", "DefaultExperiment"))
    if de is not None:
        start = rd.float_attr(de, "startTime", 0.0) or 0.0
        stop = rd.float_attr(de, "stopTime")
        ann = de.find(_q("ssd", "Annotations"))
        for a in ann if ann is not None else []:
            alg = (
                a.find(f"{_q('osp', 'Algorithm')}/{_q('osp', 'FixedStepAlgorithm')}")
                if a.get("type") == _OSP_TYPE
                else None
            )
            if alg is not None:
                base_step = rd.float_attr(alg, "baseStepSize")
    ssp = SspSystem(
        path, label, root.get("name", ""), version, comps, connections, sys_connectors, rd.units, start, stop, base_step
    )
    problems.extend(rd.problems)
    problems.extend(_check_connections(ssp))
    if problems:
        raise errors.ScenarioError(f"{label}: the system cannot be read", problems)
    return ssp


def _check_connections(ssp: SspSystem) -> list[str]:
    problems = []
    for c in ssp.connections:
        here = f"{ssp.where(c.line)}: connection {c}"
        for elem, con, end in ((c.start_element, c.start_connector, "start"), (c.end_element, c.end_connector, "end")):
            if elem is None:
                if con not in ssp.connectors:
                    problems.append(
                        f"{here}: the system has no connector '{con}' "
                        f"(system connectors: {', '.join(ssp.connectors) or 'none'})"
                    )
                continue
            comp = ssp.components.get(elem)
            if comp is None:
                problems.append(
                    f"{here}: {end}Element '{elem}' is no component of the system "
                    f"(components: {', '.join(ssp.components) or 'none'})"
                )
            elif con not in comp.connectors:
                problems.append(
                    f"{here}: component '{elem}' declares no connector '{con}' "
                    "(every connected connector must be declared under its <ssd:Connectors>)"
                )
            elif comp.connectors[con].kind not in ("input", "output"):
                problems.append(
                    f"{here}: connector '{elem}.{con}' is a {comp.connectors[con].kind}; "
                    "only inputs and outputs can be connected (bind parameters with ParameterBindings)"
                )
    return problems
