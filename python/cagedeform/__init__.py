"""cagedeform: cage-based deformation of triangle meshes (mean value
coordinates, Laplacian / ARAP cage solver, OBJ meshes, automatic cages).

A thin ctypes layer over libcagedeform (bundled): every call releases the
GIL, arrays are numpy arrays ((n, 3) float64 or float32 points, (m, 3)
integer triangles), passed without a copy when C-contiguous of the dtype
the library takes; a wrong shape or dtype is a ValueError naming the
argument, and a failed call raises cagedeform.Error (a ValueError for bad
arguments or input, an OSError for files) with the library's message.

    import cagedeform as cd
    out = cd.deform("model.obj", "cage.obj", "cage_deformed.obj")   # (n, 3) float64

    cage = cd.Cage(cage_vertices, cage_triangles)
    binding = cage.bind(points)              # or cd.Binding(cage, points)
    one = binding.evaluate(deformed_cage)    # (V, 3) -> (n, 3)
    many = binding.evaluate(frames)          # (F, V, 3) -> (F, n, 3) float32, one pass over the weights

    same = cd.evaluate_streamed(cage, points, frames)   # no weight matrix: tiles bound and dropped
    cd.evaluate_streamed(cage, points, frames, sink=lambda block: ...)   # block by block

    hb = cd.HandleBinding(cage, points, handles=[4, 5, 6, 7])   # Laplacian solver fixed at bind time
    posed = hb.pose({4: t4, 5: t5, 6: t6, 7: t7})                # any order; points x handles per pose
"""
import os

import numpy as np

from ._core import (ArgumentError, Binding, Cage, Context, Error, InputError, Mesh, Solver, autocage,
                    autocage_measure, list_devices, load_obj, trim, vertex_normals, write_obj)
from ._core import IOError_ as IOError  # noqa: A001 (an OSError)
from ._core import MemoryError_ as MemoryError  # noqa: A001 (a MemoryError)
from ._handles import HandleBinding, bind_file_kind, load_bind_file
from ._stream import StreamBlock, bind_to_file, evaluate_streamed, memory_limit, stream_tile_points
from . import _core, _lib

__version__ = _lib.cd_version().decode()
__all__ = ["ArgumentError", "Binding", "Cage", "Context", "Error", "HandleBinding", "InputError", "IOError",
           "MemoryError", "Mesh", "Solver", "StreamBlock", "autocage", "autocage_measure", "bind_file_kind", "bind_to_file",
           "deform",
           "evaluate_streamed", "list_devices", "load_bind_file", "load_obj", "memory_limit", "stream_tile_points",
           "trim", "vertex_normals", "write_obj", "__version__"]

if tuple(int(x) for x in __version__.split(".")[:2]) != _lib.API_VERSION:
    raise ImportError("cagedeform: the bundled library is %s, this package needs %d.%d.x"
                      % (__version__, *_lib.API_VERSION))


def _vertices_of(name, x, context):
    if isinstance(x, (str, bytes, os.PathLike)):
        return Mesh(x, context).vertices
    if isinstance(x, Mesh):
        return x.vertices
    if isinstance(x, Cage):
        return x.vertices
    return x


def _cage_of(cage, context):
    if isinstance(cage, Cage):
        return cage
    if isinstance(cage, (str, bytes, os.PathLike)):
        cage = Mesh(cage, context)
    if isinstance(cage, Mesh):
        return Cage(cage.vertices, cage.triangles, context)
    if isinstance(cage, tuple) and len(cage) == 2:
        return Cage(cage[0], cage[1], context)
    raise ValueError("cage: expected a Cage, a Mesh, an OBJ path or (vertices, triangles), got %s"
                     % type(cage).__name__)


def deform(model, cage, deformed, streaming=None, context=None):
    """Deforms a model through a cage: what `cagedeform deform` computes.

    model: (n, 3) points, a Mesh or an OBJ path; cage: a Cage, a Mesh, an
    OBJ path or (vertices, triangles); deformed: the deformed cage's
    vertices ((V, 3), or (F, V, 3) for several frames), a Mesh or an OBJ
    path.  Returns the deformed points ((n, 3) float64, or (F, n, 3)
    float32 for several frames).  streaming: True evaluates without the
    weight matrix (evaluate_streamed), False binds densely, None (the
    default) streams when the dense weights would exceed the context's
    memory limit, as the command line does; the results are equal to float
    rounding."""
    c = _cage_of(cage, context)
    points = np.asarray(_vertices_of("model", model, context))
    moved = np.asarray(_vertices_of("deformed", deformed, context))
    if streaming is None:
        ctx = _core._ctx(context)
        dense = _lib.cd_binding_bytes(len(points), c.vertex_count, _core.PRECISIONS[ctx.precision])
        limit = memory_limit(ctx)
        streaming = bool(limit) and dense > limit
    if streaming:
        return evaluate_streamed(c, points, moved, context=context)
    binding = Binding(c, points, context)
    if moved.ndim == 2:
        binding.check_cage(moved, context=context)
    return binding.evaluate(moved, context=context)
