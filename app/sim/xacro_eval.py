"""xacro's `${...}` expressions, evaluated without Python's `eval`.

xacro evaluates each expression with `eval` and a name filter, which a package defeats without
typing a dunder (`python.vars(python.type(xacro.load_yaml))['__globals__']` reaches `os`).
`safe_eval` here walks the expression's syntax tree instead and knows only:

- literals (numbers, strings, True/False/None, lists, tuples, dicts), properties and macro
  parameters by name, and YAML data loaded with `xacro.load_yaml` (keys by `.` or `[]`);
- arithmetic, comparisons, `and`/`or`/`not`, `a if c else b`, indexing and slices;
- calls of a fixed list of functions: `math`'s (also without `math.`), `abs min max round int
  float str bool len sum sorted list tuple dict range` (also under `python.`) and
  `xacro.load_yaml`, `xacro.dotify`, `xacro.arg`, `xacro.fatal`, `xacro.tokenize`.

Everything else (attributes of anything but `math.`, `python.`, `xacro.` and YAML data, any
name starting with `_`, f-strings, comprehensions, lambdas, `*args`) is refused, naming the
construct. Results are bounded (numbers of at most MAX_INT_BITS bits, strings and lists of at
most MAX_LENGTH items) so an expression cannot eat the memory either. An error inside an
allowed call says which call failed, not the values it was given.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Callable, Mapping
from typing import Any

MAX_LENGTH = 1_000_000  # characters of a string, items of a list or range
MAX_INT_BITS = 4096
BUILTINS = ("abs", "min", "max", "round", "int", "float", "str", "bool", "len", "sum",
            "sorted", "list", "tuple", "dict", "range")
XACRO_FUNCTIONS = ("load_yaml", "dotify", "arg", "fatal", "tokenize")
SCALARS = (int, float, str, bool, type(None))

BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod,
    ast.Pow: operator.pow}
UNARY: dict[type, Callable[[Any], Any]] = {ast.USub: operator.neg, ast.UAdd: operator.pos,
                                           ast.Not: operator.not_}
COMPARE: dict[type, Callable[[Any, Any], Any]] = {
    ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
    ast.Gt: operator.gt, ast.GtE: operator.ge, ast.In: lambda a, b: a in b,
    ast.NotIn: lambda a, b: a not in b, ast.Is: operator.is_, ast.IsNot: operator.is_not}


class Refused(Exception):
    """An expression uses something xacro packages may not (the message names it)."""


class Evaluator:
    """Evaluates expressions against xacro's symbol table with the allowed functions."""

    def __init__(self, namespaces: Mapping[str, Any], data_types: tuple[type, ...],
                 namespace_type: type, own_errors: tuple[type[BaseException], ...] = ()):
        self.data_types = data_types  # YAML wrappers: attribute access reads their keys
        self.namespace_type = namespace_type
        self.own_errors = own_errors  # xacro's: their messages are its own, passed on as such
        # By identity: xacro's own objects (some wrapped to warn that they are deprecated
        # without their `python.` or `xacro.` prefix), under the name a message uses.
        allowed: dict[int, str] = {}
        for name in BUILTINS:
            for found in (namespaces["python"].get(name), namespaces.get(name)):
                if found is not None:
                    allowed[id(found)] = name
        for name, value in vars(math).items():
            if callable(value) and not name.startswith("_"):
                allowed[id(value)] = f"math.{name}"
        for name in XACRO_FUNCTIONS:
            for found in (namespaces["xacro"].get(name), namespaces.get(name)):
                if found is not None:
                    allowed[id(found)] = f"xacro.{name}"
        self.allowed = allowed

    def __call__(self, expr: str, symbols: Mapping[str, Any],
                 local: Mapping[str, Any] | None = None) -> Any:
        try:
            tree = ast.parse(expr.strip(), mode="eval")
        except SyntaxError as exc:
            raise Refused(f"not an expression ({exc.msg})") from None
        return self.value(tree.body, symbols, local or {})

    # -- nodes -------------------------------------------------------------------------------

    def value(self, node: ast.AST, symbols: Mapping[str, Any], local: Mapping[str, Any]) -> Any:
        """The node's value (checked to be data or an allowed function)."""
        method = getattr(self, f"_{type(node).__name__}", None)
        if method is None:
            raise Refused(f"{_construct(node)} is not allowed in an expression")
        return method(node, symbols, local)

    def _Constant(self, node: ast.Constant, *_: Any) -> Any:
        if not isinstance(node.value, SCALARS):
            raise Refused(f"a {type(node.value).__name__} literal is not allowed")
        return node.value

    def _Name(self, node: ast.Name, symbols: Mapping[str, Any], local: Mapping[str, Any]) -> Any:
        if node.id.startswith("_"):
            raise Refused(f"the name {node.id!r} (names starting with '_' are refused)")
        if node.id in local:
            found = local[node.id]
        else:
            try:
                found = symbols[node.id]
            except KeyError:
                raise NameError(f"name '{node.id}' is not defined") from None
        return self.checked(found, node.id)

    def _Attribute(self, node: ast.Attribute, symbols: Mapping[str, Any],
                   local: Mapping[str, Any]) -> Any:
        if node.attr.startswith("_"):
            raise Refused(f"the attribute {node.attr!r} (names starting with '_' are refused)")
        base = self.value(node.value, symbols, local)
        if isinstance(base, self.namespace_type):
            try:
                return self.checked(base[node.attr], node.attr)
            except KeyError:
                raise NameError(f"name '{node.attr}' is not defined") from None
        if isinstance(base, self.data_types):
            return self.checked(getattr(base, node.attr), node.attr)
        raise Refused(f"the attribute .{node.attr} of a {type(base).__name__} (only math., "
                      "python., xacro. and YAML data have attributes here)")

    def _Subscript(self, node: ast.Subscript, symbols: Mapping[str, Any],
                   local: Mapping[str, Any]) -> Any:
        base = self.value(node.value, symbols, local)
        if not isinstance(base, str | list | tuple | dict):
            raise Refused(f"indexing a {type(base).__name__}")
        index = self.value(node.slice, symbols, local)
        return self.checked(base[index], "an item")

    def _Slice(self, node: ast.Slice, symbols: Mapping[str, Any],
               local: Mapping[str, Any]) -> slice:
        parts = [None if p is None else self.value(p, symbols, local)
                 for p in (node.lower, node.upper, node.step)]
        return slice(*parts)

    def _BinOp(self, node: ast.BinOp, symbols: Mapping[str, Any],
               local: Mapping[str, Any]) -> Any:
        op = BINARY.get(type(node.op))
        if op is None:
            raise Refused(f"the operator {type(node.op).__name__}")
        left, right = self.value(node.left, symbols, local), self.value(node.right, symbols, local)
        _check_size(type(node.op), left, right)
        return self.checked(_apply(op, type(node.op).__name__, left, right), "a result")

    def _UnaryOp(self, node: ast.UnaryOp, symbols: Mapping[str, Any],
                 local: Mapping[str, Any]) -> Any:
        op = UNARY.get(type(node.op))
        if op is None:
            raise Refused(f"the operator {type(node.op).__name__}")
        return _apply(op, type(node.op).__name__, self.value(node.operand, symbols, local))

    def _BoolOp(self, node: ast.BoolOp, symbols: Mapping[str, Any],
                local: Mapping[str, Any]) -> Any:
        result: Any = None
        for item in node.values:
            result = self.value(item, symbols, local)
            if isinstance(node.op, ast.And) and not result:
                return result
            if isinstance(node.op, ast.Or) and result:
                return result
        return result

    def _Compare(self, node: ast.Compare, symbols: Mapping[str, Any],
                 local: Mapping[str, Any]) -> bool:
        left = self.value(node.left, symbols, local)
        for op, item in zip(node.ops, node.comparators, strict=True):
            right = self.value(item, symbols, local)
            if not _apply(COMPARE[type(op)], type(op).__name__, left, right):
                return False
            left = right
        return True

    def _IfExp(self, node: ast.IfExp, symbols: Mapping[str, Any],
               local: Mapping[str, Any]) -> Any:
        chosen = node.body if self.value(node.test, symbols, local) else node.orelse
        return self.value(chosen, symbols, local)

    def _List(self, node: ast.List, symbols: Mapping[str, Any], local: Mapping[str, Any]) -> list:
        return [self.value(item, symbols, local) for item in node.elts]

    def _Tuple(self, node: ast.Tuple, symbols: Mapping[str, Any],
               local: Mapping[str, Any]) -> tuple:
        return tuple(self.value(item, symbols, local) for item in node.elts)

    def _Dict(self, node: ast.Dict, symbols: Mapping[str, Any], local: Mapping[str, Any]) -> dict:
        if any(key is None for key in node.keys):
            raise Refused("'**' in a dict")
        return {self.value(k, symbols, local): self.value(v, symbols, local)  # type: ignore
                for k, v in zip(node.keys, node.values, strict=True)}

    def _Call(self, node: ast.Call, symbols: Mapping[str, Any], local: Mapping[str, Any]) -> Any:
        function = self.value(node.func, symbols, local)
        name = self.allowed.get(id(function))
        if name is None:
            raise Refused("calling anything but the listed functions")
        if any(isinstance(a, ast.Starred) for a in node.args) or any(
                k.arg is None for k in node.keywords):
            raise Refused(f"'*' or '**' arguments to {name}()")
        args = [self.value(a, symbols, local) for a in node.args]
        kwargs = {k.arg: self.value(k.value, symbols, local) for k in node.keywords}
        try:
            result = function(*args, **kwargs)
        except (Refused, NameError, *self.own_errors):
            raise
        except Exception as exc:
            # The values it was given may be a file's text: say which call, not what with.
            raise ValueError(f"{name}() failed ({type(exc).__name__})") from None
        return self.checked(result, f"{name}()")

    # -- values ------------------------------------------------------------------------------

    def checked(self, found: Any, what: str) -> Any:
        """`found` when it is data, a namespace or an allowed function; else Refused."""
        if isinstance(found, SCALARS + (list, tuple, dict, range)) or isinstance(
                found, self.data_types + (self.namespace_type,)) or id(found) in self.allowed:
            if isinstance(found, str | list | tuple | dict | range) and len(found) > MAX_LENGTH:
                raise Refused(f"{what} is longer than {MAX_LENGTH}")
            if isinstance(found, int) and found.bit_length() > MAX_INT_BITS:
                raise Refused(f"{what} is a number of more than {MAX_INT_BITS} bits")
            return found
        raise Refused(f"{what} is a {type(found).__name__}, which expressions may not use")


def _apply(op: Callable[..., Any], name: str, *operands: Any) -> Any:
    try:
        return op(*operands)
    except Exception as exc:
        raise ValueError(f"the operator {name} failed ({type(exc).__name__})") from None


def _check_size(op: type, left: Any, right: Any) -> None:
    """Refuse a power or a repetition whose result would be huge, before computing it."""
    if op is ast.Pow and isinstance(left, int) and isinstance(right, int) and right > 0:
        if abs(left) > 1 and right * max(left.bit_length(), 1) > MAX_INT_BITS:
            raise Refused(f"a power of more than {MAX_INT_BITS} bits")
    if op is ast.Mod and isinstance(left, str) and re.search(r"%[-+ #0]*\*|%[-+ #0]*\d{4,}", left):
        raise Refused("a %-format with a width of thousands or '*'")
    if op is ast.Mult:
        for seq, times in ((left, right), (right, left)):
            if isinstance(seq, str | list | tuple) and isinstance(times, int):
                if len(seq) * times > MAX_LENGTH:
                    raise Refused(f"a repetition longer than {MAX_LENGTH}")


def _construct(node: ast.AST) -> str:
    """What a refused node is, in words."""
    names = {"JoinedStr": "an f-string", "FormattedValue": "an f-string", "Lambda": "a lambda",
             "ListComp": "a comprehension", "SetComp": "a comprehension",
             "DictComp": "a comprehension", "GeneratorExp": "a comprehension",
             "NamedExpr": "':='", "Starred": "'*'", "Set": "a set", "Await": "await",
             "Yield": "yield", "YieldFrom": "yield"}
    return names.get(type(node).__name__, type(node).__name__)


def install(xacro_module: Any) -> Evaluator:
    """Make xacro evaluate every `${...}` with an Evaluator; returns it."""
    symbols = xacro_module._global_symbols
    evaluator = Evaluator(symbols, (xacro_module.YamlDictWrapper, xacro_module.YamlListWrapper),
                          xacro_module.NameSpace, (xacro_module.XacroException,))
    xacro_module.safe_eval = evaluator
    return evaluator
