"""ctypes declarations of include/cagedeform.h (API 0.2).

The library is loaded with ctypes.CDLL, so every call releases the GIL for
its whole duration (callbacks take it back while they run)."""
import ctypes
import ctypes.util
import os
from ctypes import (CFUNCTYPE, POINTER, Structure, c_char, c_char_p, c_double, c_float, c_int, c_int32, c_int64,
                    c_size_t, c_uint64, c_void_p)

API_VERSION = (0, 2)
ERROR_SIZE = 2048


def _load():
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.environ.get("CAGEDEFORM_LIBRARY"), os.path.join(here, "_native", "libcagedeform.so"),
                  ctypes.util.find_library("cagedeform")]
    errors = []
    for path in candidates:
        if not path:
            continue
        try:
            return ctypes.CDLL(path)
        except OSError as e:
            errors.append("%s: %s" % (path, e))
    raise ImportError("cagedeform: cannot load libcagedeform.so (%s); reinstall the package after `make`, or set "
                      "CAGEDEFORM_LIBRARY" % ("; ".join(errors) or "not bundled and not installed"))


lib = _load()

c_double_p = POINTER(c_double)
c_float_p = POINTER(c_float)
c_int32_p = POINTER(c_int32)
c_int64_p = POINTER(c_int64)

LOG_FN = CFUNCTYPE(None, c_void_p, c_int, c_char_p)
PROGRESS_FN = CFUNCTYPE(c_int, c_void_p, c_char_p, c_double)


class ContextOptions(Structure):
    _fields_ = [("struct_size", c_size_t), ("backend", c_int), ("precision", c_int), ("device_index", c_int),
                ("log", LOG_FN), ("log_user", c_void_p), ("progress", PROGRESS_FN), ("progress_user", c_void_p),
                ("memory_limit", c_size_t)]


class CageReport(Structure):
    _fields_ = [("struct_size", c_size_t), ("flipped", c_int), ("diagonal", c_double), ("min_edge", c_double),
                ("volume", c_double)]


class SolverOptions(Structure):
    _fields_ = [("struct_size", c_size_t), ("method", c_int), ("laplacian", c_int), ("weight", c_double),
                ("exact", c_int), ("arap_iterations", c_int), ("arap_tolerance", c_double)]


class AutocageOptions(Structure):
    _fields_ = [("struct_size", c_size_t), ("max_triangles", c_int64), ("margin", c_double), ("resolution", c_int),
                ("closing", c_double)]


class AutocageReport(Structure):
    _fields_ = [("struct_size", c_size_t), ("triangle_count", c_int64), ("vertex_count", c_int64),
                ("components", c_int64), ("genus", c_int64), ("resolution", c_int), ("attempts", c_int),
                ("fallback_box", c_int), ("diagonal", c_double), ("margin", c_double), ("closing", c_double),
                ("min_clearance", c_double), ("max_distance", c_double), ("mean_distance", c_double),
                ("cage_volume", c_double), ("model_volume", c_double), ("model_volume_voxel", c_int),
                ("volume_ratio", c_double), ("outside_count", c_int64), ("seconds", c_double),
                ("seconds_voxels", c_double), ("seconds_decimation", c_double), ("seconds_validation", c_double)]


def _fn(name, restype, *argtypes):
    f = getattr(lib, name)
    f.restype = restype
    f.argtypes = list(argtypes)
    return f


P = c_void_p  # opaque handles
ST = c_int    # cd_status
cd_version = _fn("cd_version", c_char_p)
cd_status_name = _fn("cd_status_name", c_char_p, c_int)
cd_context_options_init = _fn("cd_context_options_init", None, POINTER(ContextOptions))
cd_context_create = _fn("cd_context_create", ST, POINTER(ContextOptions), POINTER(P), POINTER(c_char), c_size_t)
cd_context_destroy = _fn("cd_context_destroy", None, P)
cd_context_trim = _fn("cd_context_trim", None, P)
cd_last_error = _fn("cd_last_error", c_char_p, P)
cd_list_devices = _fn("cd_list_devices", ST, P, POINTER(c_char), c_size_t, POINTER(c_size_t), POINTER(c_int))
cd_device_name = _fn("cd_device_name", ST, P, POINTER(c_char), c_size_t, POINTER(c_size_t))
cd_cage_create = _fn("cd_cage_create", ST, P, c_double_p, c_int64, c_int32_p, c_int64, POINTER(P),
                     POINTER(CageReport))
cd_cage_destroy = _fn("cd_cage_destroy", None, P)
cd_cage_vertex_count = _fn("cd_cage_vertex_count", c_int64, P)
cd_cage_triangle_count = _fn("cd_cage_triangle_count", c_int64, P)
cd_cage_vertices = _fn("cd_cage_vertices", c_double_p, P)
cd_cage_triangles = _fn("cd_cage_triangles", c_int32_p, P)
cd_cage_winding = _fn("cd_cage_winding", ST, P, P, c_double_p, c_int64, c_double_p, c_int64_p)
cd_binding_bytes = _fn("cd_binding_bytes", c_uint64, c_int64, c_int64, c_int)
cd_bind = _fn("cd_bind", ST, P, P, c_double_p, c_int64, POINTER(P))
cd_bind_f = _fn("cd_bind_f", ST, P, P, c_float_p, c_int64, POINTER(P))
cd_binding_destroy = _fn("cd_binding_destroy", None, P)
cd_binding_point_count = _fn("cd_binding_point_count", c_int64, P)
cd_binding_near_surface_count = _fn("cd_binding_near_surface_count", c_int64, P)
cd_binding_cage_vertex_count = _fn("cd_binding_cage_vertex_count", c_int64, P)
cd_binding_cage_triangle_count = _fn("cd_binding_cage_triangle_count", c_int64, P)
cd_binding_precision = _fn("cd_binding_precision", c_int, P)
cd_binding_rest_cage = _fn("cd_binding_rest_cage", c_double_p, P)
cd_binding_cage_triangles = _fn("cd_binding_cage_triangles", c_int32_p, P)
cd_binding_rest_points = _fn("cd_binding_rest_points", c_double_p, P)
cd_binding_set_triangles = _fn("cd_binding_set_triangles", ST, P, P, c_int32_p, c_int64)
cd_binding_triangles = _fn("cd_binding_triangles", c_int32_p, P, c_int64_p)
cd_binding_weights = _fn("cd_binding_weights", ST, P, P, c_int64, c_double_p, c_size_t)
cd_binding_check_cage = _fn("cd_binding_check_cage", ST, P, P, c_double_p, c_int64, c_int32_p, c_int64)
cd_evaluate = _fn("cd_evaluate", ST, P, P, c_double_p, c_size_t, c_double_p, c_size_t)
cd_evaluate_f = _fn("cd_evaluate_f", ST, P, P, c_double_p, c_size_t, c_float_p, c_size_t)
cd_evaluate_ff = _fn("cd_evaluate_ff", ST, P, P, c_float_p, c_size_t, c_float_p, c_size_t)
cd_evaluate_batch = _fn("cd_evaluate_batch", ST, P, P, c_int64, c_double_p, c_size_t, c_float_p, c_size_t)
cd_evaluate_batch_ff = _fn("cd_evaluate_batch_ff", ST, P, P, c_int64, c_float_p, c_size_t, c_float_p, c_size_t)
cd_binding_save = _fn("cd_binding_save", ST, P, P, c_char_p)
cd_binding_load = _fn("cd_binding_load", ST, P, c_char_p, POINTER(P))
cd_binding_serialized_size = _fn("cd_binding_serialized_size", c_uint64, P)
cd_binding_serialize = _fn("cd_binding_serialize", ST, P, P, c_void_p, c_size_t)
cd_binding_deserialize = _fn("cd_binding_deserialize", ST, P, c_void_p, c_size_t, POINTER(P))
cd_solver_options_init = _fn("cd_solver_options_init", None, POINTER(SolverOptions))
cd_solver_create = _fn("cd_solver_create", ST, P, P, c_int32_p, c_int64, POINTER(SolverOptions), POINTER(P))
cd_solver_destroy = _fn("cd_solver_destroy", None, P)
cd_solver_set_handles = _fn("cd_solver_set_handles", ST, P, P, c_int32_p, c_int64)
cd_solver_solve = _fn("cd_solver_solve", ST, P, P, c_double_p, c_size_t, c_double_p, c_size_t)
cd_solver_handle_count = _fn("cd_solver_handle_count", c_int64, P)
cd_solver_factorization_count = _fn("cd_solver_factorization_count", c_int, P)
cd_solver_analysis_count = _fn("cd_solver_analysis_count", c_int, P)
cd_solver_last_iterations = _fn("cd_solver_last_iterations", c_int, P)
cd_mesh_load_obj = _fn("cd_mesh_load_obj", ST, P, c_char_p, POINTER(P))
cd_mesh_destroy = _fn("cd_mesh_destroy", None, P)
cd_mesh_vertex_count = _fn("cd_mesh_vertex_count", c_int64, P)
cd_mesh_triangle_count = _fn("cd_mesh_triangle_count", c_int64, P)
cd_mesh_vertices = _fn("cd_mesh_vertices", c_double_p, P)
cd_mesh_triangles = _fn("cd_mesh_triangles", c_int32_p, P)
cd_mesh_save_obj = _fn("cd_mesh_save_obj", ST, P, P, c_double_p, c_size_t, c_char_p)
cd_mesh_normals = _fn("cd_mesh_normals", ST, P, P, c_double_p, c_size_t, c_double_p, c_size_t)
cd_vertex_normals = _fn("cd_vertex_normals", ST, P, c_double_p, c_int64, c_int32_p, c_int64, c_double_p, c_size_t)
cd_write_obj = _fn("cd_write_obj", ST, P, c_char_p, c_double_p, c_int64, c_int32_p, c_int64)
cd_autocage_options_init = _fn("cd_autocage_options_init", None, POINTER(AutocageOptions))
cd_autocage = _fn("cd_autocage", ST, P, c_double_p, c_int64, c_int32_p, c_int64, POINTER(AutocageOptions),
                  POINTER(c_double_p), c_int64_p, POINTER(c_int32_p), c_int64_p, POINTER(AutocageReport))
cd_autocage_measure = _fn("cd_autocage_measure", ST, P, c_double_p, c_int64, c_int32_p, c_int64, c_double_p, c_int64,
                          c_int32_p, c_int64, POINTER(AutocageReport))
cd_free = _fn("cd_free", None, c_void_p)


# Streamed evaluation and handle-space bindings
class StreamBlock(Structure):
    _fields_ = [("first_point", c_int64), ("point_count", c_int64), ("first_frame", c_int64),
                ("frame_count", c_int64), ("positions", c_float_p), ("positions_d", c_double_p)]


STREAM_SINK_FN = CFUNCTYPE(c_int, c_void_p, POINTER(StreamBlock))
cd_memory_limit = _fn("cd_memory_limit", c_uint64, P)
cd_evaluate_streamed = _fn("cd_evaluate_streamed", ST, P, P, c_double_p, c_int64, c_int64, c_double_p, c_size_t, c_int,
                           STREAM_SINK_FN, c_void_p)
cd_stream_tile_points = _fn("cd_stream_tile_points", c_int64, P, c_int64, c_int64)
cd_bind_handles = _fn("cd_bind_handles", ST, P, P, c_double_p, c_int64, c_int32_p, c_int64, POINTER(SolverOptions),
                      POINTER(P))
cd_handle_binding_destroy = _fn("cd_handle_binding_destroy", None, P)
cd_handle_binding_point_count = _fn("cd_handle_binding_point_count", c_int64, P)
cd_handle_binding_handle_count = _fn("cd_handle_binding_handle_count", c_int64, P)
cd_handle_binding_handles = _fn("cd_handle_binding_handles", c_int32_p, P)
cd_handle_binding_cage_vertex_count = _fn("cd_handle_binding_cage_vertex_count", c_int64, P)
cd_handle_binding_cage_triangle_count = _fn("cd_handle_binding_cage_triangle_count", c_int64, P)
cd_handle_binding_rest_cage = _fn("cd_handle_binding_rest_cage", c_double_p, P)
cd_handle_binding_cage_triangles = _fn("cd_handle_binding_cage_triangles", c_int32_p, P)
cd_handle_binding_rest_points = _fn("cd_handle_binding_rest_points", c_double_p, P)
cd_handle_binding_solver = _fn("cd_handle_binding_solver", None, P, POINTER(SolverOptions))
cd_handle_binding_separable = _fn("cd_handle_binding_separable", c_int, P)
cd_handle_binding_responses = _fn("cd_handle_binding_responses", c_float_p, P, POINTER(c_double_p))
cd_handle_binding_set_triangles = _fn("cd_handle_binding_set_triangles", ST, P, P, c_int32_p, c_int64)
cd_handle_binding_triangles = _fn("cd_handle_binding_triangles", c_int32_p, P, c_int64_p)
cd_handle_binding_pose = _fn("cd_handle_binding_pose", ST, P, P, c_int32_p, c_double_p, c_int64, c_double_p, c_size_t)
cd_handle_binding_pose_f = _fn("cd_handle_binding_pose_f", ST, P, P, c_int32_p, c_double_p, c_int64, c_float_p,
                               c_size_t)
cd_handle_binding_save = _fn("cd_handle_binding_save", ST, P, P, c_char_p)
cd_handle_binding_load = _fn("cd_handle_binding_load", ST, P, c_char_p, POINTER(P))
cd_bind_file_kind = _fn("cd_bind_file_kind", ST, P, c_char_p, POINTER(c_int))


class BindTimings(Structure):
    _fields_ = [("struct_size", c_size_t), ("total", c_double), ("device", c_double), ("kernels", c_double),
                ("kernel_cache", c_int), ("bind", c_double), ("prepare", c_double), ("kernel", c_double),
                ("careful", c_double), ("normalize", c_double), ("pairs", c_int64), ("careful_pairs", c_int64),
                ("recomputed_points", c_int64)]


class BindSaveReport(Structure):
    _fields_ = [("struct_size", c_size_t), ("tile_points", c_int64), ("outside_count", c_int64),
                ("winding_points", c_int64), ("near_surface_count", c_int64), ("file_bytes", c_uint64),
                ("write_seconds", c_double), ("outside_seconds", c_double), ("timings", BindTimings)]


cd_bind_save_streamed = _fn("cd_bind_save_streamed", ST, P, P, c_double_p, c_int64, c_int32_p, c_int64, c_char_p,
                            POINTER(BindSaveReport))
BIND_KINDS = {1: "weights", 2: "handles"}
