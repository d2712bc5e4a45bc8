"""MuJoCo's step and the current contacts reached from compiled code, so that a compiled loop can run
many control periods with their physics in one call: ``mj_step`` is called in the C library the
bindings load, and ``mjData``'s contact list and constraint forces are read at the offsets of the C
structs, laid out with ctypes from the declarations MuJoCo ships (:mod:`mujoco.introspect`) and
checked once per process against the bindings' own views of a stepped scene with contacts
(:func:`layout` is None where anything differs: the caller then steps through the bindings)."""

from __future__ import annotations

import ctypes
import functools
import os

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: C scalar types of MuJoCo's structs (enums, ``mjt*``, are ints).
_SCALARS = {"int": ctypes.c_int, "unsigned int": ctypes.c_uint, "float": ctypes.c_float,
            "double": ctypes.c_double, "mjtNum": ctypes.c_double, "size_t": ctypes.c_size_t,
            "uintptr_t": ctypes.c_size_t, "mjtSize": ctypes.c_int64, "int64_t": ctypes.c_int64,
            "uint64_t": ctypes.c_uint64, "mjtByte": ctypes.c_ubyte, "mjtBool": ctypes.c_ubyte,
            "char": ctypes.c_char}
#: The offsets :func:`layout` returns, in this order (bytes; ``STRIDE``: the size of one mjContact).
NCON, NEFC, CONTACT, EFC_FORCE, STRIDE, GEOM1, GEOM2, EFC_ADDRESS, DIM, FRAME, POS, FRICTION = range(12)
_CONTACT_FIELDS = ("geom1", "geom2", "efc_address", "dim", "frame", "pos", "friction")

#: The scene the offsets are checked on: a box resting on a plane (contacts and constraint forces).
_PROBE_SCENE = ('<mujoco><worldbody><geom type="plane" size="1 1 .1"/><body pos="0 0 .04"><freejoint/>'
                '<geom type="box" size=".05 .05 .05"/></body></worldbody></mujoco>')
_LIBRARY = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
if os.path.exists(_LIBRARY):
    llvm.load_library_permanently(_LIBRARY)  # compiled code resolves mj_step by name in it
_mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))


def _ctype(t):
    from mujoco.introspect import ast_nodes as ast
    if isinstance(t, ast.PointerType):
        return ctypes.c_void_p
    if isinstance(t, ast.ArrayType):
        c = _ctype(t.inner_type)
        for n in reversed(t.extents):
            c = c * n
        return c
    if t.name in _SCALARS:
        return _SCALARS[t.name]
    if t.name.startswith("mjt"):
        return ctypes.c_int
    return _struct(t.name)


@functools.cache
def _struct(name: str) -> type:
    """The ctypes layout of MuJoCo's struct ``name`` from its shipped declaration."""
    from mujoco.introspect import structs
    return type(name, (ctypes.Structure,), {"_fields_": [(f.name, _ctype(f.type))
                                                          for f in structs.STRUCTS[name].fields]})


@functools.cache
def layout() -> np.ndarray | None:
    """The offsets (int64, order of ``NCON``..``FRICTION``) of ``mjData``'s contact count,
    constraint count, contact list and constraint forces and of the contact fields the pads' sensors
    read, once checked against the bindings on a box resting on a plane; None where the library or
    the declarations are not what this process runs."""
    try:
        D, C = _struct("mjData"), _struct("mjContact")
    except (ImportError, KeyError, TypeError, AttributeError):
        return None
    if not os.path.exists(_LIBRARY):
        return None
    m = mujoco.MjModel.from_xml_string(_PROBE_SCENE)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    raw, c = D.from_address(d._address), d.contact
    offsets = np.array([D.ncon.offset, D.nefc.offset, D.contact.offset, D.efc_force.offset, ctypes.sizeof(C),
                        *(getattr(C, f).offset for f in _CONTACT_FIELDS)], dtype=np.int64)
    base = c.dist.ctypes.data if d.ncon else 0
    same = (d.ncon > 0 and d.nefc > 0 and raw.ncon == d.ncon and raw.nefc == d.nefc and raw.time == d.time
            and raw.contact == base and raw.efc_force == d.efc_force.ctypes.data
            and c.geom1.strides[0] == ctypes.sizeof(C) and ctypes.sizeof(C) % 8 == 0
            and all(getattr(c, f).ctypes.data - base == getattr(C, f).offset for f in _CONTACT_FIELDS)
            and all(getattr(C, f).offset % 8 == 0 for f in ("frame", "pos", "friction")))
    return offsets if same else None


@intrinsic
def _pointer(typingctx, address):  # pragma: no cover - compiled
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)
    return types.voidptr(address), codegen


@njit(cache=True)
def step(m, d, nstep):  # pragma: no cover - compiled
    """``nstep`` physics steps of the mjModel and mjData at the addresses ``m``, ``d``."""
    for _ in range(nstep):
        _mj_step(m, d)


@njit(cache=True)
def contacts(d, offsets):  # pragma: no cover - compiled
    """The current contacts of the mjData at ``d`` (geom1, geom2, efc_address, dim, frame (n, 9), pos
    (n, 3), friction (n, 5): views of its contact list) and its constraint forces (nefc,), as the
    bindings' ``d.contact`` and ``d.efc_force`` give them."""
    ncon = carray(_pointer(d + offsets[NCON]), (1,), np.int32)[0]
    nefc = carray(_pointer(d + offsets[NEFC]), (1,), np.int32)[0]
    at = carray(_pointer(d + offsets[CONTACT]), (1,), np.int64)[0]
    f_at = carray(_pointer(d + offsets[EFC_FORCE]), (1,), np.int64)[0]
    ints = carray(_pointer(at), (ncon, offsets[STRIDE] // 4), np.int32)
    reals = carray(_pointer(at), (ncon, offsets[STRIDE] // 8), np.float64)
    fr, po, mu = offsets[FRAME] // 8, offsets[POS] // 8, offsets[FRICTION] // 8
    return (ints[:, offsets[GEOM1] // 4], ints[:, offsets[GEOM2] // 4], ints[:, offsets[EFC_ADDRESS] // 4],
            ints[:, offsets[DIM] // 4], reals[:, fr:fr + 9], reals[:, po:po + 3], reals[:, mu:mu + 5],
            carray(_pointer(f_at), (nefc,), np.float64))
