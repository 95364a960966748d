"""``--where``: a condition on the runs table in pandas query syntax, evaluated by the
Parquet reader.

``drillctl runs show --where`` and :meth:`~drillctl.store.reading.DatabaseReader.read_runs`
take the syntax of :meth:`pandas.DataFrame.query` and :func:`parse_where` translates it into
a pyarrow compute expression, which the reader evaluates part by part and row group by row
group on the columns the condition names (:mod:`drillctl.store.scan`), so no table of every
run is ever built.  The supported part of the syntax (:data:`SUPPORTED`):

* comparisons ``== != < <= > >=`` between columns, numbers and quoted strings, chained
  (``100 < rop_ft_per_hr <= 300``); ``in`` / ``not in`` a list, and ``==`` / ``!=`` a list
  (pandas reads those as ``in`` / ``not in``);
* ``and``, ``or``, ``not`` and their pandas spellings ``&``, ``|``, ``~`` (``&`` and ``|``
  with the precedence of ``and`` and ``or``, as pandas gives them);
* arithmetic ``+ - * / **`` and unary minus (``/`` divides as real numbers), ``abs(x)``;
* ``x.isna()``, ``x.notna()`` (and ``isnull``/``notnull``), a boolean column alone
  (``loops_stable``);
* dotted names of stored columns as they are, other odd names in backquotes
  (:func:`drillctl.store.query.quote_columns`).

Missing values compare as pandas compares NaN: a comparison with one is false, except
``!=`` (and ``not in``), which is true.  Anything else (functions, attributes, ``@``
variables, string methods) is refused with a message naming what cannot be evaluated and
listing what can: a condition is never evaluated in part.
"""

from __future__ import annotations

import ast
import functools
import operator
import re
from dataclasses import dataclass
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from drillctl.errors import StoreError

from .query import quote_columns, stored_as

__all__ = ["SUPPORTED", "Where", "parse_where"]

#: What a condition may use (said in every refusal).
SUPPORTED = ("comparisons (== != < <= > >=, chained), and/or/not (& | ~), in / not in "
             "[a list], + - * / ** and abs(), x.isna() / x.notna(), column names, numbers, "
             "quoted strings, True/False")

#: String literals and backquoted names (each one token of its own).
_LITERAL = re.compile(r"""('(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*"|`[^`]*`)""")


@dataclass(frozen=True)
class Where:
    """A parsed condition.

    Attributes
    ----------
    text : str
        As the user wrote it.
    expression : pyarrow.compute.Expression
        Boolean, never null (missing values handled as pandas does).
    columns : tuple of str
        The stored columns it reads.
    """

    text: str
    expression: pc.Expression
    columns: tuple[str, ...]


class _Refused(Exception):
    """A part of the condition that cannot be evaluated (its text and why)."""


@dataclass(frozen=True)
class _Node:
    """A translated sub-expression: a constant (``expr`` None) or an expression of some
    kind (``number``, ``text``, ``boolean``, ``condition``: a never-null boolean)."""

    kind: str
    expr: pc.Expression | None = None
    value: Any = None

    @property
    def constant(self) -> bool:
        return self.expr is None

    def as_expr(self) -> pc.Expression:
        return pc.scalar(self.value) if self.expr is None else self.expr


def _kind_of_type(t: pa.DataType) -> str:
    if pa.types.is_boolean(t):
        return "boolean"
    if pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t):
        return "number"
    if pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_dictionary(t):
        return "text"
    return str(t)


def _kind_of_value(v: Any) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int | float):
        return "number"
    if isinstance(v, str):
        return "text"
    if isinstance(v, list):
        return "list"
    return type(v).__name__


_COMPARE = {ast.Eq: ("equal", operator.eq), ast.NotEq: ("not_equal", operator.ne),
            ast.Lt: ("less", operator.lt), ast.LtE: ("less_equal", operator.le),
            ast.Gt: ("greater", operator.gt), ast.GtE: ("greater_equal", operator.ge)}
_ARITH = {ast.Add: ("add", operator.add), ast.Sub: ("subtract", operator.sub),
          ast.Mult: ("multiply", operator.mul), ast.Div: ("divide", operator.truediv),
          ast.Pow: ("power", operator.pow)}
_NULL_TESTS = {"isna": True, "isnull": True, "notna": False, "notnull": False}


class _Translator:
    def __init__(self, schema: pa.Schema, names: dict[str, str], source: str):
        self.schema = schema
        self.names = names  # placeholder -> column
        self.source = source
        self.used: list[str] = []

    def text(self, node: ast.AST) -> str:
        seg = ast.get_source_segment(self.source, node) or type(node).__name__
        for ph, col in self.names.items():
            seg = seg.replace(ph, f"`{col}`")
        return seg

    def refuse(self, node: ast.AST, why: str) -> _Refused:
        return _Refused(f"{self.text(node)!r} {why}")

    def column(self, node: ast.AST, name: str) -> _Node:
        if name not in self.schema.names:
            raise StoreError(f"unknown column {name!r}")
        if name not in self.used:
            self.used.append(name)
        return _Node(_kind_of_type(self.schema.field(name).type), pc.field(name))

    def condition(self, node: ast.AST) -> pc.Expression:
        """A sub-expression that must be a condition (a boolean column alone counts)."""
        n = self.visit(node)
        if n.kind == "condition":
            return n.as_expr()
        if n.kind == "boolean":
            return pc.scalar(bool(n.value)) if n.constant else pc.coalesce(
                n.expr, pc.scalar(False))
        raise self.refuse(node, f"is a {n.kind}, not a condition")

    def visit(self, node: ast.AST) -> _Node:
        method = getattr(self, f"visit_{type(node).__name__}", None)
        if method is None:
            raise self.refuse(node, "cannot be evaluated by the Parquet reader")
        return method(node)

    def visit_Expression(self, node: ast.Expression) -> _Node:
        return _Node("condition", self.condition(node.body))

    def visit_Name(self, node: ast.Name) -> _Node:
        return self.column(node, self.names.get(node.id, node.id))

    def visit_Constant(self, node: ast.Constant) -> _Node:
        if isinstance(node.value, bool | int | float | str):
            return _Node(_kind_of_value(node.value), value=node.value)
        raise self.refuse(node, "is not a number, quoted string or True/False")

    def visit_List(self, node: ast.List | ast.Tuple) -> _Node:
        values = []
        for elt in node.elts:
            n = self.visit(elt)
            if not n.constant:
                raise self.refuse(node, "is a list holding a column: a list holds values")
            values.append(n.value)
        return _Node("list", value=values)

    visit_Tuple = visit_List

    def visit_UnaryOp(self, node: ast.UnaryOp) -> _Node:
        if isinstance(node.op, ast.Not | ast.Invert):
            return _Node("condition", ~self.condition(node.operand))
        n = self.visit(node.operand)
        if n.kind != "number":
            raise self.refuse(node, f"negates a {n.kind}")
        if isinstance(node.op, ast.UAdd):
            return n
        return _Node("number", value=-n.value) if n.constant else _Node(
            "number", pc.negate(n.expr))

    def visit_BoolOp(self, node: ast.BoolOp) -> _Node:
        parts = [self.condition(v) for v in node.values]
        op = operator.and_ if isinstance(node.op, ast.And) else operator.or_
        return _Node("condition", functools.reduce(op, parts))

    def visit_BinOp(self, node: ast.BinOp) -> _Node:
        entry = _ARITH.get(type(node.op))
        if entry is None:
            raise self.refuse(node, "uses an operator the Parquet reader does not evaluate")
        name, py = entry
        a, b = self.visit(node.left), self.visit(node.right)
        if a.kind != "number" or b.kind != "number":
            raise self.refuse(node, f"does arithmetic on a {a.kind} and a {b.kind}")
        if a.constant and b.constant:
            try:
                return _Node("number", value=py(a.value, b.value))
            except (ArithmeticError, ValueError) as exc:
                raise self.refuse(node, f"cannot be computed: {exc}") from None
        x, y = a.as_expr(), b.as_expr()
        if name in ("divide", "power"):  # as real numbers, as pandas divides
            x, y = x.cast(pa.float64()), y.cast(pa.float64())
        return _Node("number", getattr(pc, name)(x, y))

    def visit_Call(self, node: ast.Call) -> _Node:
        f = node.func
        if node.keywords or (isinstance(f, ast.Name) and f.id in self.names):
            raise self.refuse(node, "is a call the Parquet reader does not evaluate")
        if isinstance(f, ast.Name) and f.id == "abs" and len(node.args) == 1:
            n = self.visit(node.args[0])
            if n.kind != "number":
                raise self.refuse(node, f"takes abs() of a {n.kind}")
            return _Node("number", value=abs(n.value)) if n.constant else _Node(
                "number", pc.abs(n.expr))
        if isinstance(f, ast.Attribute) and f.attr in _NULL_TESTS and not node.args:
            n = self.visit(f.value)
            if n.constant:
                raise self.refuse(node, "tests a value, not a column")
            missing = n.expr.is_null(nan_is_null=True)
            return _Node("condition", missing if _NULL_TESTS[f.attr] else ~missing)
        raise self.refuse(node, "is a call the Parquet reader does not evaluate")

    def visit_Compare(self, node: ast.Compare) -> _Node:
        parts = []
        left = node.left
        for op, right in zip(node.ops, node.comparators, strict=True):
            parts.append(self.compare(node, op, self.visit(left), self.visit(right)))
            left = right
        return _Node("condition", functools.reduce(operator.and_, parts))

    def compare(self, node: ast.Compare, op: ast.cmpop, a: _Node, b: _Node) -> pc.Expression:
        if isinstance(op, ast.Eq | ast.NotEq) and b.kind == "list":
            op = ast.In() if isinstance(op, ast.Eq) else ast.NotIn()
        if isinstance(op, ast.In | ast.NotIn):
            if b.kind != "list" or a.constant:
                raise self.refuse(node, "tests membership of something other than a column "
                                  "in a list of values")
            kinds = {_kind_of_value(v) for v in b.value}
            if kinds - {a.kind} and not (a.kind == "number" and kinds <= {"number"}):
                raise self.refuse(node, f"looks for values ({', '.join(sorted(kinds))}) in "
                                  f"a {a.kind} column")
            try:
                found = pc.is_in(a.expr, value_set=pa.array(b.value))
            except (pa.ArrowException, TypeError) as exc:
                raise self.refuse(node, f"cannot be evaluated: {exc}") from None
            found = pc.coalesce(found, pc.scalar(False))
            return found if isinstance(op, ast.In) else ~found
        name, py = _COMPARE[type(op)]
        if a.kind != b.kind:
            quote = " (quote a value to compare with text)" if "text" in (a.kind, b.kind) else ""
            raise self.refuse(node, f"compares a {a.kind} with a {b.kind}{quote}")
        if a.kind == "list":
            raise self.refuse(node, "compares two lists")
        if a.constant and b.constant:
            return pc.scalar(bool(py(a.value, b.value)))
        result = getattr(pc, name)(a.as_expr(), b.as_expr())
        # a missing value compares as pandas compares NaN: false, but != is true
        return pc.coalesce(result, pc.scalar(isinstance(op, ast.NotEq)))


def _prepare(text: str, columns: list[str]) -> tuple[str, dict[str, str]]:
    """Python source for ``text``: dotted column names and backquoted names replaced by
    placeholders, ``&``/``|`` by ``and``/``or`` (pandas' precedence), ``@`` refused."""
    quoted = quote_columns(text, columns)
    names: dict[str, str] = {}
    out = []
    for i, part in enumerate(_LITERAL.split(quoted)):
        if i % 2 and part.startswith("`"):
            ph = f"__column_{len(names)}__"
            names[ph] = part[1:-1]
            out.append(ph)
        elif i % 2:
            out.append(part)
        else:
            if "@" in part:
                raise _Refused("'@' names a Python variable, which a stored condition cannot"
                               " use")
            out.append(part.replace("&", " and ").replace("|", " or "))
    return "".join(out), names


def parse_where(text: str, schema: pa.Schema) -> Where:
    """The condition ``text`` over columns of ``schema`` as a pyarrow expression.

    Raises
    ------
    StoreError
        For a syntax error, an unknown column, a design key named by its TOML key (the
        message names the column that stores it), mismatched types, or a part of pandas'
        syntax that the reader does not evaluate (named, with :data:`SUPPORTED`); each
        message lists the available columns.
    """
    available = "available columns: " + ", ".join(schema.names)
    hint = stored_as(text)
    if hint:  # a design key: its values are in a fixed-unit schema column
        raise StoreError(f"bad where expression {text!r}: {hint}; write the column (its "
                         "values in that unit)")
    try:
        source, names = _prepare(text.strip(), list(schema.names))
        tree = ast.parse(source.strip(), mode="eval")
        tr = _Translator(schema, names, source.strip())
        expression = tr.visit(tree).as_expr()
        # types checked on no rows: an error here names the condition, not a part
        schema.empty_table().select(tr.used).filter(expression)
    except _Refused as exc:
        raise StoreError(f"bad where expression {text!r}: {exc}; a condition may use "
                         f"{SUPPORTED}; {available}") from None
    except SyntaxError as exc:
        raise StoreError(f"bad where expression {text!r}: not valid syntax ({exc.msg}); "
                         f"{available}") from None
    except StoreError as exc:
        raise StoreError(f"bad where expression {text!r}: {exc}; {available}") from None
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise StoreError(f"bad where expression {text!r}: cannot be evaluated ({exc}); "
                         f"{available}") from None
    return Where(text, expression, tuple(tr.used))
