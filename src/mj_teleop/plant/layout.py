"""Where ``mjData`` keeps what the compiled tick reads of a step's contacts.

The compiled tick reads the plate's contacts straight from MuJoCo's memory (``mjData``'s
``ncon``, ``nefc``, ``contact``, ``efc_J``, ``efc_force``, and each ``mjContact``'s
``geom``, ``efc_address``, ``dim``, ``frame``) instead of through the Python binding's
views, which cost about 2.8 µs a tick in contact to build.  The structs' layouts are
not guessed: they are laid out by ``ctypes`` from ``mujoco.introspect``, the
declarations the installed MuJoCo's bindings are generated from, and checked against
the binding on the live data (``contact_table``) before a run trusts them.
"""

from __future__ import annotations

import ctypes
import functools
import math

import mujoco
import numpy as np
from mujoco.introspect import ast_nodes, structs

__all__ = ["CONTACT_FIELDS", "DATA_FIELDS", "LayoutError", "contact_table", "struct"]

#: MuJoCo's scalar types as ctypes lays them out (mjtype.h: mjtNum double, mjtSize
#: int64_t, mjtBool a C bool, mjtByte unsigned char).
_SCALARS = {
    "int": ctypes.c_int, "unsigned int": ctypes.c_uint, "char": ctypes.c_char,
    "float": ctypes.c_float, "double": ctypes.c_double, "mjtNum": ctypes.c_double,
    "mjtSize": ctypes.c_int64, "size_t": ctypes.c_size_t, "uintptr_t": ctypes.c_size_t,
    "uint64_t": ctypes.c_uint64, "mjtBool": ctypes.c_bool, "mjtByte": ctypes.c_ubyte,
}
#: The ``mjData`` fields the table gives the offsets of, in its order.
DATA_FIELDS = ("ncon", "nefc", "contact", "efc_J", "efc_force")
#: The ``mjContact`` fields, in the table's order after the struct's size.
CONTACT_FIELDS = ("geom", "efc_address", "dim", "frame")


class LayoutError(RuntimeError):
    """The layout laid out from ``mujoco.introspect`` disagrees with the binding."""


def _ctype(t: object) -> type:
    if isinstance(t, ast_nodes.PointerType):
        return ctypes.c_void_p
    if isinstance(t, ast_nodes.ArrayType):
        return _ctype(t.inner_type) * math.prod(t.extents)
    if isinstance(t, ast_nodes.ValueType):
        if t.name in _SCALARS:
            return _SCALARS[t.name]
        return struct(t.name)
    raise LayoutError(f"mujoco.introspect: a field of type {t!r} has no layout here")


@functools.cache
def struct(name: str) -> type[ctypes.Structure]:
    """MuJoCo's struct ``name`` (``mjData``, ``mjContact``, ...) as a ``ctypes``
    Structure, field for field from ``mujoco.introspect``."""
    decl = structs.STRUCTS[name]
    fields = []
    for f in decl.fields:
        if not isinstance(f, ast_nodes.StructFieldDecl):
            raise LayoutError(f"mujoco.introspect: {name} has an anonymous member here")
        fields.append((f.name, _ctype(f.type)))
    return type(name, (ctypes.Structure,), {"_fields_": fields})


def _pointer_fields() -> list[str]:
    return [f.name for f in structs.STRUCTS["mjData"].fields
            if isinstance(f.type, ast_nodes.PointerType)]


def _check(data: mujoco.MjData) -> None:
    """Every pointer field the binding shows as a non-empty array, and the counts, read
    at the laid-out offsets, must be the binding's own."""
    layout = struct("mjData")
    base = data._address
    for name in ("ncon", "nefc"):
        off = getattr(layout, name).offset
        got = ctypes.c_int.from_address(base + off).value
        if got != getattr(data, name):
            raise LayoutError(f"mjData.{name}: {got} at offset {off}, the binding has "
                              f"{getattr(data, name)}")
    checked = 0
    for name in _pointer_fields():
        view = getattr(data, name, None)
        if not isinstance(view, np.ndarray) or view.size == 0:
            continue
        off = getattr(layout, name).offset
        got = ctypes.c_void_p.from_address(base + off).value
        if got is None:  # NULL (an array this model does not use): the binding shows a stand-in
            continue
        if got != view.ctypes.data:
            raise LayoutError(f"mjData.{name}: {got:#x} at offset {off}, the binding's "
                              f"array is at {view.ctypes.data:#x}")
        checked += 1
    if not checked:
        raise LayoutError("mjData: no pointer field to check the layout against")
    contact = struct("mjContact")
    if data.ncon:  # this step's contacts: where they are, a struct's size apart
        at = ctypes.c_void_p.from_address(base + layout.contact.offset).value
        for name in CONTACT_FIELDS:
            view = getattr(data.contact, name)
            if (at + getattr(contact, name).offset != view.ctypes.data
                    or view.strides[0] != ctypes.sizeof(contact)):
                raise LayoutError(f"mjContact.{name}: the binding's array is not at the "
                                  "laid-out offset, a struct's size apart")
    # mjContact: its array fields' places relative to each other, on a struct of the
    # binding's own (its scalars lie between them, laid out from the same declaration)
    layout, one = struct("mjContact"), mujoco.MjContact()
    arrays = [f.name for f in structs.STRUCTS["mjContact"].fields
              if isinstance(f.type, ast_nodes.ArrayType)]
    first = getattr(one, arrays[0]).ctypes.data
    for name in arrays[1:]:
        got = getattr(layout, name).offset - getattr(layout, arrays[0]).offset
        if got != getattr(one, name).ctypes.data - first:
            raise LayoutError(f"mjContact.{name}: {got} bytes after {arrays[0]}, the "
                              f"binding's {getattr(one, name).ctypes.data - first}")


def contact_table(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The int64 row the compiled tick reads contacts with: ``data``'s address, the
    offsets of ``DATA_FIELDS`` in ``mjData``, ``sizeof(mjContact)``, the offsets of
    ``CONTACT_FIELDS`` in it, then ``model.nv``.  Raises ``LayoutError`` when the layout
    does not reproduce the binding's pointers and counts on ``data``."""
    _check(data)
    d, c = struct("mjData"), struct("mjContact")
    return np.array([data._address, *(getattr(d, f).offset for f in DATA_FIELDS),
                     ctypes.sizeof(c), *(getattr(c, f).offset for f in CONTACT_FIELDS),
                     model.nv], dtype=np.int64)
