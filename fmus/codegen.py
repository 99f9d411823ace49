"""Generate flat C and Python functions from sympy expressions (common subexpressions shared).

The same expression graph, after the same rewriting, is printed twice: as C99 (compiled into
the FMUs and into the twin's shared library) and as plain Python with :mod:`math` (the twin's
reference backend).  Both evaluate identical operations in identical order, so they agree to
rounding.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import sympy as sp
from sympy.codegen.rewriting import create_expand_pow_optimization, optimize
from sympy.printing.c import C99CodePrinter
from sympy.printing.pycode import PythonCodePrinter

__all__ = ["GeneratedModule", "generate_module", "source_hash", "write_if_changed"]

_EXPAND_POW = [create_expand_pow_optimization(4)]


def source_hash(*paths: Path) -> str:
    """SHA-256 of the concatenated bytes of ``paths`` (the generator's inputs)."""
    digest = hashlib.sha256()
    for path in paths:
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class GeneratedModule:
    """Text of a generated C header, C source and Python module."""

    header: str
    c_source: str
    python: str


def _prepare(exprs):
    """Common-subexpression elimination, then integer powers rewritten as products."""
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), order="none")
    subs = [(s, optimize(e, _EXPAND_POW)) for s, e in subs]
    reduced = [optimize(e, _EXPAND_POW) for e in reduced]
    return subs, reduced


def _input_doc(inputs):
    lines = []
    for arg, syms in inputs:
        names = ", ".join(str(s) for s in syms)
        lines.append(f"{arg}[{len(syms)}] = [{names}]")
    return lines


def _output_doc(outputs):
    return [f"{arg}[{len(exprs)}] (row-major)" for arg, exprs in outputs]


def generate_module(prefix: str, functions, banner: str) -> GeneratedModule:
    """Print ``functions`` as C and Python.

    Parameters
    ----------
    prefix : str
        Prefix of the C function names (``prefix_name``); the Python names are bare.
    functions : list
        ``(name, doc, inputs, outputs)`` tuples; ``inputs`` is a list of
        ``(argument, symbols)``, ``outputs`` a list of ``(argument, expressions)``.
    banner : str
        Text of the "generated, do not edit" banner (without comment markers).

    Returns
    -------
    GeneratedModule

    Examples
    --------
    >>> x = sp.Symbol("x")
    >>> m = generate_module("demo", [("sq", "x^2", [("a", [x])], [("y", [x**2])])], "demo")
    >>> "y[0] = x*x;" in m.c_source
    True
    """
    cpr, ppr = C99CodePrinter(), PythonCodePrinter({"standard": "python3"})
    guard = f"{prefix.upper()}_GENERATED_H"
    head = [f"/* {line} */" if line else "/* */" for line in banner.splitlines()]
    h = head + ["", f"#ifndef {guard}", f"#define {guard}", ""]
    c = head + ["", "#include <math.h>", f'#include "{prefix}.h"', ""]
    py = [f"# {line}".rstrip() for line in banner.splitlines()]
    sigs = {name: (tuple(len(x) for _, x in ins), tuple(len(x) for _, x in outs)) for name, _, ins, outs in functions}
    py += [
        '"""Generated model functions (pure Python backend of the twin)."""',
        "",
        "import math",
        "",
        f"__all__ = {[f[0] for f in functions] + ['SIGNATURES']!r}",
        "",
        "#: name -> (input array sizes, output array sizes), in argument order",
        f"SIGNATURES = {sigs!r}",
        "",
    ]

    for name, doc, inputs, outputs in functions:
        exprs = [e for _, es in outputs for e in es]
        subs, reduced = _prepare(exprs)
        docs = [doc, "inputs:"] + ["  " + d for d in _input_doc(inputs)]
        docs += ["outputs:"] + ["  " + d for d in _output_doc(outputs)]
        c_args = [f"const double *{a}" for a, _ in inputs] + [f"double *{a}" for a, _ in outputs]
        sig = f"void {prefix}_{name}({', '.join(c_args)})"
        h += ["/*"] + [f" * {d}" for d in docs] + [" */", sig + ";", ""]
        c += [sig, "{"]
        py += ["", f"def {name}({', '.join(a for a, _ in inputs)}):", '    """' + docs[0], ""] + [
            f"    {d}" for d in docs[1:]
        ]
        py += ["    Returns a tuple of lists, one per output.", '    """']
        used = set().union(*(e.free_symbols for _, e in subs), *(e.free_symbols for e in reduced))
        for arg, syms in inputs:
            bound = [(i, sym) for i, sym in enumerate(syms) if sym in used]
            for i, sym in bound:
                c.append(f"    const double {cpr.doprint(sym)} = {arg}[{i}];")
            if not bound:
                c.append(f"    (void){arg};")
            py.append(f"    {', '.join(ppr.doprint(s) for s in syms)}, = {arg}")
        for sym, expr in subs:
            c.append(f"    const double {cpr.doprint(sym)} = {cpr.doprint(expr)};")
            py.append(f"    {ppr.doprint(sym)} = {ppr.doprint(expr)}")
        k = 0
        ret = []
        for arg, es in outputs:
            items = []
            for i in range(len(es)):
                c.append(f"    {arg}[{i}] = {cpr.doprint(reduced[k])};")
                items.append(ppr.doprint(reduced[k]))
                k += 1
            py.append(f"    {arg} = [{', '.join(items)}]")
            ret.append(arg)
        c.append("}")
        c.append("")
        py.append(f"    return ({', '.join(ret)},)")
    h += [f"#endif /* {guard} */", ""]
    py.append("")
    return GeneratedModule("\n".join(h), "\n".join(c), "\n".join(py))


def write_if_changed(path: Path, text: str) -> bool:
    """Write ``text`` to ``path`` unless it already holds exactly that; True if written."""
    path = Path(path)
    if path.exists() and path.read_text() == text:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return True
