"""Restricted expressions for scene files: arithmetic in ``x, y, z, r`` parsed by a small
interpreter over Python's ``ast``.

Only numbers, the coordinates ``x, y, z`` and ``r = |x|``, the constants ``pi, e``,
arithmetic, comparisons, ``and/or/not`` and a fixed list of math functions are accepted;
nothing is ever passed to ``eval``.
"""

import ast
import difflib
import math

import numpy as np

__all__ = ["Expression", "FUNCTIONS", "CONSTANTS", "VARIABLES", "ALLOWED"]

FUNCTIONS = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "log": np.log, "sqrt": np.sqrt,
    "abs": np.abs, "tanh": np.tanh, "sinh": np.sinh, "cosh": np.cosh, "arctan": np.arctan,
    "atan": np.arctan, "atan2": np.arctan2, "arcsin": np.arcsin, "arccos": np.arccos,
    "min": np.minimum, "max": np.maximum, "floor": np.floor, "ceil": np.ceil,
}
CONSTANTS = {"pi": math.pi, "e": math.e}
VARIABLES = ("x", "y", "z", "r")
_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide,
           ast.Pow: np.power, ast.Mod: np.mod}
_COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
            ast.Eq: np.equal, ast.NotEq: np.not_equal}
_MAX_EXPRESSION = 500
#: what an expression may contain, as every refusal says
ALLOWED = ("an expression may use numbers, x, y, z, r (= |x|), pi, e, + - * / ** %, comparisons "
           "(< <= > >= == !=), and, or, not, parentheses and the functions " + ", ".join(sorted(FUNCTIONS)))
_OPERATOR_TEXT = {ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^",
                  ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~", ast.Is: "is", ast.IsNot: "is not",
                  ast.In: "in", ast.NotIn: "not in"}
_NODE_TEXT = {ast.Attribute: "attribute access", ast.Subscript: "indexing", ast.List: "a list", ast.Tuple: "a tuple",
              ast.Set: "a set", ast.Dict: "a dictionary", ast.Lambda: "a lambda", ast.IfExp: "an if-else expression",
              ast.ListComp: "a comprehension", ast.SetComp: "a comprehension", ast.DictComp: "a comprehension",
              ast.GeneratorExp: "a comprehension", ast.JoinedStr: "a string", ast.NamedExpr: "an assignment",
              ast.Starred: "unpacking", ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
              ast.Slice: "a slice"}


class Expression:
    """A restricted arithmetic expression in ``x, y, z`` (and ``r = |x|``), e.g.
    ``"0.3 + 0.1 * z"`` or ``"r < 0.5 and z > 0"``.

    Parameters
    ----------
    text : str
    name : str
        Used in error messages (the scene key).

    Raises
    ------
    ValueError
        Anything outside the grammar: unknown names, attributes, subscripts, calls of
        functions not in the list, strings, lambdas, ...
    """

    def __init__(self, text, name="expression"):
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"an expression must be a non-empty string; {ALLOWED}")
        if len(text) > _MAX_EXPRESSION:
            raise ValueError(f"an expression may have at most {_MAX_EXPRESSION} characters")
        source = text.strip()
        try:
            tree = ast.parse(source, mode="eval")
        except SyntaxError as err:
            raise ValueError(f"cannot parse {text!r} ({err.msg}); {ALLOWED}") from None
        self.text = text
        self.name = name
        self._source = source
        self._check(tree.body)
        self._tree = tree.body

    def _refuse(self, node, what, hint=None):
        """The error for ``node``: what it is (quoted from the text when that says more) and
        what is allowed."""
        part = ast.get_source_segment(self._source, node) or self._source
        quoted = "" if repr(part) in what else f" in {part!r}"
        hint = f" ({hint})" if hint else ""
        return ValueError(f"{what} is not allowed{quoted}{hint}; {ALLOWED}")

    def _check(self, node):
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise self._refuse(node, "a string" if isinstance(node.value, str) else "a constant other than a number")
        elif isinstance(node, ast.Name):
            if node.id not in VARIABLES and node.id not in CONSTANTS:
                close = difflib.get_close_matches(node.id, VARIABLES + tuple(CONSTANTS) + tuple(FUNCTIONS), n=1)
                raise self._refuse(node, f"the name {node.id!r}", f"did you mean {close[0]!r}?" if close else None)
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                raise self._refuse(node, f"the operator {_OPERATOR_TEXT.get(type(node.op), type(node.op).__name__)!r}")
            self._check(node.left)
            self._check(node.right)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.UAdd, ast.USub, ast.Not)):
                raise self._refuse(node, f"the operator {_OPERATOR_TEXT.get(type(node.op), type(node.op).__name__)!r}")
            self._check(node.operand)
        elif isinstance(node, ast.BoolOp):
            for v in node.values:
                self._check(v)
        elif isinstance(node, ast.Compare):
            for op in node.ops:
                if type(op) not in _COMPARE:
                    raise self._refuse(node, f"the comparison {_OPERATOR_TEXT.get(type(op), type(op).__name__)!r}")
            self._check(node.left)
            for c in node.comparators:
                self._check(c)
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise self._refuse(node, "calling something other than a function by its name")
            if node.func.id not in FUNCTIONS:
                close = difflib.get_close_matches(node.func.id, tuple(FUNCTIONS), n=1)
                raise self._refuse(node, f"the function {node.func.id!r}",
                                   f"did you mean {close[0]!r}?" if close else None)
            if node.keywords:
                raise self._refuse(node, "a keyword argument")
            for a in node.args:
                self._check(a)
        else:
            raise self._refuse(node, _NODE_TEXT.get(type(node), "this construct"))

    def __call__(self, points):
        """Evaluate on points ``(n, 3)``; returns an array ``(n,)``."""
        P = np.asarray(points, dtype=float)
        env = {"x": P[:, 0], "y": P[:, 1] if P.shape[1] > 1 else np.zeros(len(P)),
               "z": P[:, 2] if P.shape[1] > 2 else np.zeros(len(P))}
        env["r"] = np.sqrt(np.sum(P * P, axis=1))
        with np.errstate(all="ignore"):
            out = self._eval(self._tree, env)
        return np.broadcast_to(np.asarray(out, dtype=float), (len(P),)).copy()

    def _eval(self, node, env):
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            return env[node.id] if node.id in env else CONSTANTS[node.id]
        if isinstance(node, ast.BinOp):
            return _BINARY[type(node.op)](self._eval(node.left, env), self._eval(node.right, env))
        if isinstance(node, ast.UnaryOp):
            v = self._eval(node.operand, env)
            if isinstance(node.op, ast.Not):
                return np.logical_not(v)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BoolOp):
            values = [np.asarray(self._eval(v, env), dtype=bool) for v in node.values]
            combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
            out = values[0]
            for v in values[1:]:
                out = combine(out, v)
            return out
        if isinstance(node, ast.Compare):
            left = self._eval(node.left, env)
            out = True
            for op, comp in zip(node.ops, node.comparators):
                right = self._eval(comp, env)
                out = np.logical_and(out, _COMPARE[type(op)](left, right))
                left = right
            return out
        return FUNCTIONS[node.func.id](*(self._eval(a, env) for a in node.args))

    def __repr__(self):
        return f"Expression({self.text!r})"
