"""The solver's kernels, funcs and structs in double precision, made from their single-precision source.

wsph's physics is written once, in float32 (``float``, ``wp.vec3``, ``wp.mat33`` and float literals, Warp's single
precision). :func:`double` makes a float64 variant of a Warp func, a kernel's Python function or a struct by
rewriting its source as Warp would compile it: the annotations and constructors ``float``, ``wp.vec3``,
``wp.mat33`` (every float32 vector and matrix type) become ``wp.float64``, ``wp.vec3d`` and ``wp.mat33d``, every
float literal ``c`` becomes ``wp.float64(c)`` (Warp types a literal float32), and every func and struct the source
refers to (in its globals or its closure) is made double as well, recursively; integer types are left as they
are, and a ``wp.static`` expression is evaluated with the float32 values of its names (a float result becomes a
float64 constant). The variants are registered in Warp modules of their own
(``wsph.float64.<module>``), so the float32 modules are not touched.

What it is for: checking the adjoints of :mod:`wsph.gradients` against finite differences, which in float32 resolve
a derivative to about 1e-3 to 1e-2 only (the loss's round-off over the finite difference's step); the same kernels
in float64 resolve it to about 1e-9 (``tests/test_gradients.py``). The solver itself runs in float32.

What is rewritten, and what is not: names the source reads directly (``f(x)``, ``Params``, ``c``) and
``wp.<type>``; not a func reached through a module attribute (``terms.f(x)``), funcs or floats inside containers
(tuples, dicts), NumPy scalars or vector constants, nor a func's other overloads (``@wp.func`` twice under one
name: the one the name holds is made double). Warp then reports the type mismatch where one is left float32.

:func:`to_double` converts a struct instance's values (arrays copied as float64, scalars and vectors cast) and
:func:`double_array` one array. ``precision`` arguments across wsph take ``"float32"`` or ``"float64"``
(:data:`PRECISIONS`).
"""

from __future__ import annotations

import ast
import builtins
import inspect
import linecache
import textwrap
from typing import Any

import numpy as np
import warp as wp

__all__ = ["PRECISIONS", "check_precision", "double", "double_type", "to_double", "double_array", "scalar", "kernel",
           "precision_of", "typed"]

PRECISIONS = ("float32", "float64")
_MODULE = "wsph.float64"  # the Warp modules' prefix of the variants


def check_precision(precision: str) -> str:
    """``precision`` if it is one of :data:`PRECISIONS`, else a ``ValueError`` naming the argument."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    return precision


def scalar(precision: str):
    """The Warp scalar type of ``precision``: ``wp.float32`` or ``wp.float64``."""
    return wp.float64 if check_precision(precision) == "float64" else wp.float32


def typed(t, precision: str):
    """``t`` (a float32 Warp type) in ``precision``: itself, or :func:`double_type` of it."""
    return double_type(t) if check_precision(precision) == "float64" else t


def precision_of(a: wp.array) -> str:
    """``"float64"`` for an array of float64 scalars, vectors or matrices, else ``"float32"``."""
    scalar_type = getattr(a.dtype, "_wp_scalar_type_", a.dtype)
    return "float64" if scalar_type is wp.float64 else "float32"


def kernel(fn, precision: str = "float32", enable_backward: bool = True):
    """The Python function ``fn`` as a Warp kernel in a module of its own, in ``precision`` (``"float64"``: the
    kernel of :func:`double` of it, its name suffixed ``_f64``)."""
    if check_precision(precision) == "float64":
        name = fn.__qualname__ + "_f64"
        fn = double(fn)
        fn.__name__ = fn.__qualname__ = name
    return wp.kernel(fn, enable_backward=enable_backward, module="unique")


# Warp's float32 type names and their float64 counterparts, as ``wp.<name>`` in a variant's source
_TYPE_NAMES = {f"{base}{suffix}": f"{base}d" for base in ("vec2", "vec3", "vec4", "mat22", "mat33", "mat44", "quat",
                                                          "transform", "spatial_vector", "spatial_matrix")
               for suffix in ("", "f")}
_TYPE_NAMES.update({"float32": "float64"})
_NAMED = {getattr(wp, a): getattr(wp, b) for a, b in _TYPE_NAMES.items()}  # wp.vec3 -> wp.vec3d, ...


def double_type(t):
    """The float64 counterpart of a Warp type or annotation: ``float``/``wp.float32`` -> ``wp.float64``, a float32
    vector or matrix type -> float64 of the same shape, ``wp.array(dtype=T)`` -> ``wp.array(dtype=double(T))`` of
    the same ndim, a struct -> its variant (:func:`double`); other types (integers, ``Any``) unchanged."""
    if t is float or t is wp.float32:
        return wp.float64
    if wp.types.type_is_struct(t):
        return double(t)
    if isinstance(t, wp.array):
        dtype = double_type(t.dtype)
        return t if dtype is t.dtype else wp.array(dtype=dtype, ndim=t.ndim)
    if isinstance(t, type) and t in _NAMED:
        return _NAMED[t]
    if isinstance(t, type) and wp.types.type_is_vector(t) and t._wp_scalar_type_ is wp.float32:
        return wp.types.vector(length=t._length_, dtype=wp.float64)
    if isinstance(t, type) and wp.types.type_is_matrix(t) and t._wp_scalar_type_ is wp.float32:
        return wp.types.matrix(shape=t._shape_, dtype=wp.float64)
    if isinstance(t, type) and wp.types.type_is_quaternion(t) and t._wp_scalar_type_ is wp.float32:
        return wp.types.quaternion(dtype=wp.float64)
    if isinstance(t, type) and wp.types.type_is_transformation(t) and t._wp_scalar_type_ is wp.float32:
        return wp.types.transformation(dtype=wp.float64)
    return t


_STATIC = "_static_"  # the prefix of a name inside ``wp.static(...)``, bound to its own (unconverted) value
_STATIC_VALUE = "_wsph_static_value"  # the name of _static_value in a variant's namespace


def _static_value(v):
    """A ``wp.static`` expression's value in a variant: a Python float as ``wp.float64``, anything else as it is."""
    return wp.float64(v) if isinstance(v, float) else v


class _Literals(ast.NodeTransformer):
    """Every float literal ``c`` -> ``wp.float64(c)``, ``float`` and ``wp.<float32 type>`` -> ``wp.<float64 type>``
    (:data:`_TYPE_NAMES`), outside ``wp.static(...)``; inside it (evaluated in Python at code generation) each name
    ``x`` -> ``_static_x``, bound to its own value, the literals left as they are, and the value, where it is a
    Python float, made a ``wp.float64`` constant (:func:`_static_value`)."""

    def visit_Attribute(self, node):
        if isinstance(node.value, ast.Name) and node.value.id == "wp" and node.attr in _TYPE_NAMES:
            return ast.copy_location(ast.Attribute(node.value, _TYPE_NAMES[node.attr], node.ctx), node)
        return self.generic_visit(node)

    def visit_Call(self, node):
        f = node.func
        if isinstance(f, ast.Attribute) and f.attr == "static" or isinstance(f, ast.Name) and f.id == "static":
            for arg in node.args:
                for n in ast.walk(arg):
                    if isinstance(n, ast.Name):
                        n.id = _STATIC + n.id
            node.args = [ast.Call(ast.Name(_STATIC_VALUE, ast.Load()), [arg], []) for arg in node.args]
            return node
        return self.generic_visit(node)

    def visit_Name(self, node):
        if node.id == "float" and isinstance(node.ctx, ast.Load):
            return ast.copy_location(ast.Attribute(ast.Name("wp", ast.Load()), "float64", ast.Load()), node)
        return node

    def visit_Constant(self, node):
        if isinstance(node.value, float):
            call = ast.Call(ast.Attribute(ast.Name("wp", ast.Load()), "float64", ast.Load()), [node], [])
            return ast.copy_location(call, node)
        return node


def _value(v):
    """A global or closure value as a variant's source takes it."""
    if isinstance(v, wp.Function) and not v.is_builtin():
        return double(v)
    if wp.types.type_is_struct(v):
        return double(v)
    if isinstance(v, type):
        return double_type(v)
    if isinstance(v, float):
        return wp.float64(v)
    return v


_VARIANTS: dict[int, Any] = {}  # id of the float32 object -> (it, its variant): both kept alive, so ids stay unique
_MADE: dict[int, Any] = {}  # the variants, by id (a variant is its own)


def _python_function(fn):
    """The Python function of ``fn``'s source rewritten (:class:`_Literals`), with its globals and closure mapped
    (:func:`_value`), in module ``wsph.float64.<fn's module>``."""
    source = textwrap.dedent(inspect.getsource(fn))
    tree = ast.parse(source)
    node = tree.body[0]
    if not isinstance(node, ast.FunctionDef):
        raise TypeError(f"double: {fn.__qualname__} is not a function definition")
    node.decorator_list = []
    tree = ast.fix_missing_locations(_Literals().visit(tree))
    text = ast.unparse(tree) + "\n"
    filename = f"<{_MODULE}.{fn.__module__}.{fn.__qualname__}>"
    linecache.cache[filename] = (len(text), None, text.splitlines(True), filename)
    # the names the body reads from its scope (not its arguments or locals): only these are made double, when used
    names = [n for n in ast.walk(node) if isinstance(n, ast.Name)]
    local = {n.id for n in names if not isinstance(n.ctx, ast.Load)} | {a.arg for a in ast.walk(node.args)
                                                                         if isinstance(a, ast.arg)}
    used = {n.id for n in names if isinstance(n.ctx, ast.Load)} - local
    scope = fn.__globals__ | inspect.getclosurevars(fn).nonlocals
    namespace = {name: _value(scope[name]) for name in used if name in scope}
    static_scope = vars(builtins) | scope
    namespace.update({name: static_scope[name[len(_STATIC):]] for name in used
                      if name.startswith(_STATIC) and name[len(_STATIC):] in static_scope})
    namespace[_STATIC_VALUE] = _static_value
    namespace["wp"] = wp
    namespace["__name__"] = f"{_MODULE}.{fn.__module__}"
    namespace["__builtins__"] = fn.__globals__.get("__builtins__", __builtins__)
    exec(compile(text, filename, "exec"), namespace)
    out = namespace[node.name]
    out.__qualname__ = fn.__qualname__
    out.__doc__ = fn.__doc__
    return out


def double(obj):
    """The float64 variant of ``obj`` (made once, then cached): a ``wp.func`` -> a ``wp.func``; a struct -> a struct
    whose float32 fields are float64 (``double_type``; a struct with none is itself); a plain Python function (a
    kernel's body, as :meth:`wsph._solver_kernels.key.Spec.kernel` takes it) -> a Python function, to be made a
    kernel by ``wp.kernel``."""
    cached = _VARIANTS.get(id(obj))
    if cached is not None:
        if cached[1] is None:
            raise TypeError(f"double: {obj.key} refers to itself (Warp funcs are not recursive)")
        return cached[1]
    if id(obj) in _MADE:
        return obj
    if wp.types.type_is_struct(obj):
        fields = {name: double_type(var.type) for name, var in obj.vars.items()}
        if all(fields[name] is var.type for name, var in obj.vars.items()):
            out = obj
        else:
            module = f"{_MODULE}.{obj.cls.__module__}"
            cls = type(obj.cls.__name__, (), {"__annotations__": fields, "__module__": module,
                                              "__qualname__": obj.cls.__qualname__, "__doc__": obj.cls.__doc__})
            out = wp.struct(cls)
    elif isinstance(obj, wp.Function):
        if obj.is_builtin():
            return obj
        _VARIANTS[id(obj)] = (obj, None)  # while it is made
        try:
            inline = {"forceinline": True, "noinline": False}.get(obj.inline_hint)
            out = wp.func(_python_function(obj.func), inline=inline)
        finally:
            del _VARIANTS[id(obj)]
    elif inspect.isfunction(obj):
        out = _python_function(obj)
    else:
        raise TypeError(f"double: a Warp func, struct or Python function, got {type(obj).__name__}")
    _VARIANTS[id(obj)] = (obj, out)
    _MADE[id(out)] = out
    return out


def double_array(a: wp.array, requires_grad: bool | None = None) -> wp.array:
    """A float64 copy of ``a`` (float32 scalars, vectors or matrices; others copied as they are), on its device."""
    dtype = double_type(a.dtype)
    grad = a.requires_grad if requires_grad is None else requires_grad
    if dtype is a.dtype:
        return wp.clone(a, requires_grad=grad)
    return wp.array(a.numpy().astype(np.float64), dtype=dtype, device=a.device, requires_grad=grad)


def to_double(instance):
    """A new instance of the float64 variant of ``instance``'s struct with its values: float32 arrays copied as
    float64 (:func:`double_array`), other arrays shared, scalars, vectors and nested structs converted."""
    struct = instance._cls
    out = double(struct)()
    for name, var in struct.vars.items():
        value = getattr(instance, name)
        t = double_type(var.type)
        if wp.types.type_is_struct(var.type):
            value = to_double(value)
        elif isinstance(var.type, wp.array):
            value = value if t is var.type else double_array(value)
        elif t is not var.type:
            value = t(*value) if hasattr(value, "__len__") else float(value)
        setattr(out, name, value)
    return out
