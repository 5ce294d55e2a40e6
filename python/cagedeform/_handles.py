"""Handle-space bindings (cd_bind_handles): the model's response to handle
targets under a linear cage solver, posed from targets; version 2 bind files
and the bind-file kind query."""
import collections.abc
from ctypes import byref, c_double, c_float, c_int, c_int32, c_int64, c_void_p

import numpy as np

from . import _arrays as A
from . import _lib as L
from ._core import LAPLACIANS, METHODS, Binding, Cage, _ctx, _path, _release


def _solver_options(method, laplacian, weight, exact):
    if method not in METHODS or laplacian not in LAPLACIANS:
        raise ValueError("method must be one of %s and laplacian one of %s" % (sorted(METHODS), sorted(LAPLACIANS)))
    o = L.SolverOptions()
    L.cd_solver_options_init(byref(o))
    o.method, o.laplacian, o.weight, o.exact = METHODS[method], LAPLACIANS[laplacian], float(weight), int(exact)
    return o


class HandleBinding:
    """The response of points bound to a cage to the targets of a handle set
    (cage vertex indices), with the Laplacian cage solver fixed at bind time:
    pose(targets) gives what Solver(cage, handles, ...).solve(targets)
    followed by Binding(cage, points).evaluate gives, at a cost of points x
    handles, and the binding holds points x handles numbers, not points x
    cage vertices.  Computed streamed (never the weight matrix).  ARAP is
    refused (not affine in the targets).  HandleBinding.load(path) reads a
    handle-space bind file (format version 2)."""

    def __init__(self, cage, points, handles, laplacian="uniform", weight=1.0, exact=False, method="laplacian",
                 context=None):
        ctx = _ctx(context)
        if not isinstance(cage, Cage):
            raise ValueError("cage: expected a cagedeform.Cage, got %s" % type(cage).__name__)
        o = _solver_options(method, laplacian, weight, exact)
        p = A.points("points", points, dtypes=(np.float64,))
        hs = A.indices("handles", handles)
        h = c_void_p()
        ctx._check(L.cd_bind_handles(ctx._h, cage._h, A.ptr(p, c_double), len(p), A.ptr(hs, c_int32), len(hs),
                                     byref(o), byref(h)))
        self._h = h

    @classmethod
    def load(cls, path, context=None):
        """Reads a handle-space bind file (a weights file is refused: Binding.load reads those)."""
        ctx = _ctx(context)
        h = c_void_p()
        ctx._check(L.cd_handle_binding_load(ctx._h, _path(path), byref(h)))
        b = cls.__new__(cls)
        b._h = h
        return b

    def save(self, path, context=None):
        """Writes a handle-space bind file (format version 2, atomically)."""
        ctx = _ctx(context)
        ctx._check(L.cd_handle_binding_save(ctx._h, self._h, _path(path)))

    @property
    def point_count(self):
        return L.cd_handle_binding_point_count(self._h)

    @property
    def handle_count(self):
        return L.cd_handle_binding_handle_count(self._h)

    @property
    def handles(self):
        """The bound handle set (cage vertex indices, int32), in bind order."""
        return A.copy_out(L.cd_handle_binding_handles(self._h), (self.handle_count,), np.int32)

    @property
    def cage_vertex_count(self):
        return L.cd_handle_binding_cage_vertex_count(self._h)

    @property
    def cage_triangle_count(self):
        return L.cd_handle_binding_cage_triangle_count(self._h)

    @property
    def rest_cage(self):
        return A.copy_out(L.cd_handle_binding_rest_cage(self._h), (self.cage_vertex_count, 3), np.float64)

    @property
    def cage_triangles(self):
        return A.copy_out(L.cd_handle_binding_cage_triangles(self._h), (self.cage_triangle_count, 3), np.int32)

    @property
    def rest_points(self):
        return A.copy_out(L.cd_handle_binding_rest_points(self._h), (self.point_count, 3), np.float64)

    @property
    def rest_targets(self):
        """The handles' rest positions (handle_count, 3), in bind order."""
        return self.rest_cage[self.handles]

    @property
    def solver(self):
        """The solver it was bound with: dict(method, laplacian, weight, exact)."""
        o = L.SolverOptions()
        L.cd_handle_binding_solver(self._h, byref(o))
        names = {v: k for k, v in LAPLACIANS.items()}
        return {"method": "laplacian", "laplacian": names.get(o.laplacian, str(o.laplacian)), "weight": o.weight,
                "exact": bool(o.exact)}

    @property
    def separable(self):
        """True when the responses separate per coordinate (one field per handle)."""
        return bool(L.cd_handle_binding_separable(self._h))

    @property
    def responses(self):
        """(responses, base): the response fields (point_count, handle_count) float32
        when separable, else (point_count, 9 * handle_count), and the model for
        the rest targets (point_count, 3) float64 (copies)."""
        base = L.c_double_p()
        r = L.cd_handle_binding_responses(self._h, byref(base))
        fields = self.handle_count * (1 if self.separable else 9)
        return (A.copy_out(r, (self.point_count, fields), np.float32),
                A.copy_out(base, (self.point_count, 3), np.float64))

    @property
    def triangles(self):
        """Model triangles kept with the binding (shape (0, 3) if none)."""
        count = c_int64()
        p = L.cd_handle_binding_triangles(self._h, byref(count))
        return A.copy_out(p, (count.value, 3), np.int32)

    @triangles.setter
    def triangles(self, tris):
        t = A.triangles("triangles", tris, allow_none=True)
        ctx = _ctx(None)
        ctx._check(L.cd_handle_binding_set_triangles(ctx._h, self._h, A.ptr(t, c_int32), len(t)))

    def pose(self, targets, handles=None, out=None, dtype=np.float64, context=None):
        """The model (point_count, 3) for handle targets: targets (k, 3) for
        handles (k cage vertex indices: the bound set, in any order; None: the
        bound order, self.handles), or a mapping {cage vertex: target}.  Another
        handle set raises InputError naming what differs.  dtype float64
        (cd_handle_binding_pose) or float32 (_pose_f); out: an array to fill."""
        ctx = _ctx(context)
        if isinstance(targets, collections.abc.Mapping):
            if handles is not None:
                raise ValueError("handles: not with a mapping of targets (its keys are the handles)")
            handles = list(targets.keys())
            targets = [targets[k] for k in handles]
            handles = np.array(handles, dtype=np.int64).reshape(-1)
        hs = self.handles if handles is None else A.indices("handles", handles)
        t = A.points("targets", targets, dtypes=(np.float64,), rows=len(hs))
        want = np.dtype(dtype).type
        if want not in A.FLOATS:
            raise ValueError("dtype must be float64 or float32, not %s" % np.dtype(want))
        o = A.output("pose", out, (self.point_count, 3), want)
        if want == np.float64:
            ctx._check(L.cd_handle_binding_pose(ctx._h, self._h, A.ptr(hs, c_int32), A.ptr(t, c_double), len(hs),
                                                A.ptr(o, c_double), o.size))
        else:
            ctx._check(L.cd_handle_binding_pose_f(ctx._h, self._h, A.ptr(hs, c_int32), A.ptr(t, c_double), len(hs),
                                                  A.ptr(o, c_float), o.size))
        return o

    def __repr__(self):
        return "<cagedeform.HandleBinding: %d points, %d handles, %d cage vertices>" % (
            self.point_count, self.handle_count, self.cage_vertex_count)

    def __del__(self):
        _release(self, "cd_handle_binding_destroy")


def bind_file_kind(path, context=None):
    """What the bind file at path holds, from its header: "weights" (format
    version 1, Binding.load) or "handles" (version 2, HandleBinding.load)."""
    ctx = _ctx(context)
    kind = c_int()
    ctx._check(L.cd_bind_file_kind(ctx._h, _path(path), byref(kind)))
    return L.BIND_KINDS[kind.value]


def load_bind_file(path, context=None):
    """A Binding or a HandleBinding, as the file's kind says."""
    if bind_file_kind(path, context) == "handles":
        return HandleBinding.load(path, context)
    return Binding.load(path, context)

