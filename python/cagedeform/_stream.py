"""Streamed evaluation (cd_evaluate_streamed): deformed positions tile by
tile, without the points x cage vertices weight matrix; memory_limit,
stream_tile_points and bind files written tile by tile (bind_to_file)."""
import collections
from ctypes import byref, c_double, c_int32, sizeof

import numpy as np

from . import _arrays as A
from . import _lib as L
from ._core import Cage, _ctx, _path

StreamBlock = collections.namedtuple("StreamBlock", "first_point point_count first_frame frame_count positions")
StreamBlock.__doc__ = """One block of streamed positions: points [first_point, first_point +
point_count) of frames [first_frame, first_frame + frame_count); positions is
a (frame_count, point_count, 3) array of the caller's own (a copy: it may be
kept)."""


def memory_limit(context=None):
    """Bytes of weights the context allows: its memory_limit, else the memory
    available now (0 if unknown).  A dense Binding larger than this is refused;
    evaluate_streamed never needs it."""
    return int(L.cd_memory_limit(_ctx(context)._h))


def stream_tile_points(point_count, cage_vertex_count, context=None):
    """Points per tile evaluate_streamed uses for point_count points in a cage
    of cage_vertex_count vertices (or a Cage) under the context's memory limit."""
    if isinstance(cage_vertex_count, Cage):
        cage_vertex_count = cage_vertex_count.vertex_count
    n = L.cd_stream_tile_points(_ctx(context)._h, int(point_count), int(cage_vertex_count))
    if n < 1:
        raise ValueError("stream_tile_points: point_count (%d) and cage_vertex_count (%d) must be at least 1"
                         % (int(point_count), int(cage_vertex_count)))
    return n


def _output_dtype(dtype, single):
    want = np.dtype(dtype if dtype is not None else (np.float64 if single else np.float32)).type
    if want not in A.FLOATS:
        raise ValueError("dtype must be float64 or float32, not %s" % np.dtype(want))
    return want


def _make_sink(state, double, sink, out):
    """The C sink: hands each block to sink (a copy) or into out; an exception
    (any, KeyboardInterrupt included) is kept in state and stops the stream."""
    def trampoline(user, block_p):
        try:
            b = block_p.contents
            shape = (b.frame_count, b.point_count, 3)
            src = np.ctypeslib.as_array(b.positions_d if double else b.positions, shape=shape)
            if out is not None:
                out[b.first_frame:b.first_frame + b.frame_count, b.first_point:b.first_point + b.point_count] = src
                return 0
            block = StreamBlock(b.first_point, b.point_count, b.first_frame, b.frame_count, src.copy())
            return 1 if sink(block) is False else 0
        except BaseException as e:  # noqa: B902 (re-raised in the caller)
            state["error"] = e
            return 1
    return L.STREAM_SINK_FN(trampoline)


def evaluate_streamed(cage, points, cages, sink=None, dtype=None, out=None, context=None):
    """Deformed positions of points bound to cage for one deformed cage ((V, 3))
    or many frames ((F, V, 3)), without the weight matrix: the points are bound
    tile by tile (the same weights as Binding, so the results equal
    cage.bind(points).evaluate(cages) to float rounding), each tile multiplied
    by all frames, then dropped.

    sink=None: returns the positions, (n, 3) for one cage or (F, n, 3), as
    Binding.evaluate does (one frame float64, several float32; dtype= picks;
    out= fills an array of yours).  With sink, a callable, returns None and
    calls sink(block) for each StreamBlock (every point of every frame exactly
    once, tiles in order); return False from it to stop (cagedeform.IOError
    with the library's message).  An exception raised in the sink stops the
    stream and is raised again here.  The sink must not use the context of
    this call (RuntimeError): make calls inside it with another Context."""
    ctx = _ctx(context)
    if not isinstance(cage, Cage):
        raise ValueError("cage: expected a cagedeform.Cage, got %s" % type(cage).__name__)
    p = A.points("points", points, dtypes=(np.float64,))
    c, single = A.frames("cages", cages, cage.vertex_count)
    c = np.ascontiguousarray(c, dtype=np.float64)
    want = _output_dtype(dtype, single)
    if sink is not None and not callable(sink):
        raise ValueError("sink: expected a callable taking a StreamBlock, got %s" % type(sink).__name__)
    if sink is not None and out is not None:
        raise ValueError("out: not with a sink (the sink receives the positions)")
    result = None
    if sink is None:
        shape = (len(p), 3) if single else (len(c), len(p), 3)
        result = A.output("evaluate_streamed", out, shape, want)
    state = {"error": None}
    callback = _make_sink(state, want == np.float64, sink,
                          None if result is None else result.reshape((len(c), len(p), 3)))
    ctx._busy = "evaluate_streamed"
    try:
        st = L.cd_evaluate_streamed(ctx._h, cage._h, A.ptr(p, c_double), len(p), len(c), A.ptr(c, c_double), c.size,
                                    int(want == np.float64), callback, None)
    finally:
        ctx._busy = None
    if state["error"] is not None:
        raise state["error"]
    ctx._check(st)
    return result


def bind_to_file(cage, points, path, triangles=None, context=None):
    """Binds points (n x 3) to cage and writes the bind file at path tile by
    tile (cd_bind_save_streamed): the file Binding(cage, points) with those
    model triangles (m x 3 point indices, or None) and save(path) would write,
    without ever holding the weight matrix.  Returns a dict: tile_points,
    outside_count, winding_points, near_surface_count, file_bytes,
    write_seconds, outside_seconds, bind_seconds, careful_pairs, seconds."""
    ctx = _ctx(context)
    if not isinstance(cage, Cage):
        raise ValueError("cage: expected a cagedeform.Cage, got %s" % type(cage).__name__)
    p = A.points("points", points, dtypes=(np.float64,))
    t = A.triangles("triangles", triangles, allow_none=True)
    rep = L.BindSaveReport()
    rep.struct_size = sizeof(rep)
    ctx._check(L.cd_bind_save_streamed(ctx._h, cage._h, A.ptr(p, c_double), len(p), A.ptr(t, c_int32), len(t),
                                       _path(path), byref(rep)))
    return {"tile_points": rep.tile_points, "outside_count": rep.outside_count,
            "winding_points": rep.winding_points, "near_surface_count": rep.near_surface_count,
            "file_bytes": rep.file_bytes, "write_seconds": rep.write_seconds,
            "outside_seconds": rep.outside_seconds, "bind_seconds": rep.timings.bind,
            "careful_pairs": rep.timings.careful_pairs, "seconds": rep.timings.total}
