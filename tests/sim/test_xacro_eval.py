"""The xacro expression evaluator on its own: what packages may write evaluates as xacro would,
every known way out of xacro's eval is refused before anything runs."""

from __future__ import annotations

import math

import pytest
import xacro

from app.sim.xacro_eval import Evaluator, Refused

EVAL = Evaluator(xacro._global_symbols, (xacro.YamlDictWrapper, xacro.YamlListWrapper),
                 xacro.NameSpace, (xacro.XacroException,))
TABLE = xacro.Table(xacro._global_symbols)
TABLE["width"] = 0.2
TABLE["name"] = "arm"
TABLE["joints"] = [1, 2, 3]
TABLE["limits"] = xacro.YamlDictWrapper({"upper": 2.5, "nested": {"lower": -1}})

SAFE = {
    "width * 2 + 1": 1.4, "pi / 2": math.pi / 2, "math.cos(0)": 1.0, "radians(180)": math.pi,
    "-width if width > 0.1 else 0": -0.2, "name + '_link'": "arm_link", "'%.1f' % width": "0.2",
    "len(joints) == 3 and not False": True, "joints[1:]": [2, 3], "max(joints)": 3,
    "limits.upper": 2.5, "limits['nested'].lower": -1, "python.sorted([3, 1])": [1, 3],
    "2 ** 10": 1024, "python.sum(python.range(4))": 6, "{'a': 1}['a']": 1, "(1, 2)[0]": 1,
    "1 < 2 < 3": True, "'a' in name": True, "python.abs(-1)": 1,
}
HOSTILE = {
    "python.vars(python.type(xacro.load_yaml))['__globals__']": "vars is a",
    "xacro.load_yaml.__globals__": "'__globals__'",
    "python.type(1)": "type is a type",
    "().__class__.__bases__[0].__subclasses__()": "names starting with '_' are refused",
    "python.getattr(1, '__cl' + 'ass__')": "getattr",
    "'{0.__class__}'.format(1)": "attribute .format",
    "f'{1}'": "f-string",
    "(lambda: 1)()": "lambda",
    "[x for x in joints]": "comprehension",
    "__import__('os')": "'__import__'",
    "_private": "'_private'",
    "open('/etc/passwd')": "not defined",
    "9 ** 9 ** 9": "power",
    "'a' * 10 ** 8": "repetition",
    "'%999999999d' % 1": "width",
    "python.range(10 ** 9)": "longer than",
    "max(*joints)": "'*'",
    "name.upper()": "attribute .upper",
    "xacro.abs_filename('x')": "abs_filename is a function",
}


@pytest.mark.parametrize("expr", SAFE, ids=list(SAFE))
def test_what_packages_write_evaluates(expr):
    assert EVAL(expr, TABLE) == SAFE[expr]


@pytest.mark.parametrize("expr", HOSTILE, ids=list(HOSTILE))
def test_every_way_out_is_refused(expr):
    with pytest.raises((Refused, NameError)) as caught:
        EVAL(expr, TABLE)
    assert HOSTILE[expr] in str(caught.value), str(caught.value)


def test_a_failing_call_names_the_call_not_its_values():
    with pytest.raises(ValueError) as caught:
        EVAL("int(name)", TABLE)
    assert str(caught.value) == "int() failed (ValueError)"
