/*
 * cagedeform: cage-based deformation of triangle meshes.
 *
 * Model points are bound to a closed triangular cage with mean value
 * coordinates (Ju, Schaefer & Warren 2005); a deformed cage then maps every
 * point as V* = V + W (P* - P).  The cage itself can be deformed from a few
 * handles by Laplacian least squares (Sorkine et al. 2004) or ARAP, factored
 * once with CHOLMOD.
 *
 * Build against an installed copy with
 *     cc app.c $(pkg-config --cflags --libs cagedeform)
 * (static: `pkg-config --static --libs`); examples/embed.c is a complete
 * program.  The header is C99 and can be included from C++.
 *
 * Conventions
 *  - Status.  Every call that can fail returns a cd_status; CD_OK is 0.
 *    After a failure cd_last_error(ctx) is a message saying what was wrong
 *    (the argument, the file and line, the vertex or triangle, the bytes
 *    needed).  It stays until the next failing call on that context;
 *    successful calls leave it as it was.  Every function that can fail
 *    takes a context for its message; cd_context_create, which has none
 *    yet, writes it into a caller buffer (CD_ERROR_SIZE bytes always hold a
 *    whole message).  A message is at most CD_ERROR_SIZE - 1 bytes.
 *  - Messages.  A message says what failed, on which object, with the
 *    numbers: "cage triangle 7 (vertices 3 9 4) has zero area".  Indices
 *    of vertices, triangles, points, handles, weights and frames in
 *    messages are 0-based, as in the arrays of this API (and in the handle
 *    and scene files of the command line); line numbers of files count
 *    from 1.  Running out of memory names what was being allocated.
 *    Messages never name command-line options (the library has none).
 *  - NULL.  A NULL handle, array or out pointer is refused with
 *    CD_ERR_ARGUMENT, never dereferenced (an array may be NULL when its count
 *    is 0 where a function says so).  On failure a function that creates an
 *    object sets *out to NULL.  Queries on NULL return 0 or NULL; every
 *    *_destroy accepts NULL.  ctx may be NULL in calls that compute nothing
 *    with a backend (cages, the solver, bind files, meshes, normals,
 *    checks, cd_binding_weights, cd_list_devices): they work, but a failure
 *    then has no message.  cd_bind, cd_bind_f,
 *    the cd_evaluate family, cd_cage_winding and cd_device_name need a
 *    context (CD_ERR_ARGUMENT without one).
 *  - Arrays.  Inputs and outputs are flat caller-owned arrays: points and
 *    vertices "x y z" interleaved (double; float for cd_bind_f and the
 *    outputs of cd_evaluate_f / cd_evaluate_batch), triangles three 0-based
 *    int32 indices each.  Counts (points, vertices, triangles, handles,
 *    frames) are int64_t everywhere; indices stay int32_t (half the memory
 *    of the large triangle arrays, and what OBJ files and GPUs use), so a
 *    vertex or triangle count above CD_MAX_COUNT is CD_ERR_ARGUMENT.
 *    Every input array comes with its length: a count of points, vertices
 *    or triangles, or, where the count is the object's (deformed cages of
 *    the evaluate family, solver targets, mesh positions), its length in
 *    values; a length shorter than the call needs is CD_ERR_ARGUMENT with a
 *    message, and nothing past it is read.  Deformed cages may be double
 *    or float (cd_evaluate_ff, cd_evaluate_batch_ff).  Inputs are only read
 *    during the call (objects copy what they keep); nothing the caller
 *    passes is retained.  Outputs come with their capacity in values
 *    (bytes for cd_binding_serialize); a capacity below what is needed is
 *    CD_ERR_ARGUMENT with a message and nothing is written, never an
 *    overrun.  Sizes can be queried before allocating
 *    (cd_binding_point_count, cd_cage_vertex_count, cd_binding_bytes,
 *    cd_binding_serialized_size).
 *  - Text.  Text outputs (cd_list_devices, cd_device_name) take buf,
 *    buf_size and size_t *needed (may be NULL), which receives the bytes
 *    the whole text needs with its NUL.  buf NULL with buf_size 0 only
 *    queries (CD_OK).  A smaller buffer receives the text truncated and
 *    NUL-terminated, and the call returns CD_ERR_ARGUMENT with a message
 *    naming the size needed: truncation is never silent.  The err buffer of
 *    cd_context_create is truncated silently (CD_ERROR_SIZE never is).
 *  - Structs.  Option and report structs start with size_t struct_size,
 *    the size of the struct the caller was compiled with: the *_options_init
 *    functions set it (always start from them), a report's is set by the
 *    caller (cd_cage_report r = {.struct_size = sizeof r}).  The library
 *    reads and writes
 *    only the first struct_size bytes, so a program built against an older
 *    0.x header with a smaller struct keeps working (later fields take their
 *    defaults); a struct_size smaller than the 0.2.0 struct or larger than
 *    the library knows is CD_ERR_ARGUMENT with a message.
 *  - Ownership.  Objects made by cd_cage_create, cd_bind*, cd_binding_load,
 *    cd_binding_deserialize, cd_solver_create and cd_mesh_load_obj belong to
 *    the caller and are freed with the matching *_destroy.  Pointers
 *    returned by queries (cd_cage_vertices, cd_binding_rest_points, ...)
 *    belong to the object and stay valid until it is destroyed (for
 *    cd_binding_triangles: until the next cd_binding_set_triangles).  An
 *    object may be used with any context and outlive the one it was made
 *    with (a binding only hands its weights' memory back to that context
 *    when it is destroyed, if the context still lives).  Memory is
 *    malloc/free; running out is CD_ERR_MEMORY, never fatal, and the
 *    weights are checked against the memory limit before they are
 *    allocated.  A context keeps the weights' memory (from 4 MiB) of the
 *    last binding it made that was destroyed while it lived (not the
 *    internal tiles of streamed calls), for the next binding it makes of
 *    about that size: its pages then need no faulting in again.  The next
 *    binding of another size, cd_context_trim or cd_context_destroy frees
 *    it.  Above 32 MiB its pages are marked MADV_FREE, so the system takes
 *    them back when short of physical memory; the block still counts
 *    against the address space (RLIMIT_AS) and a strict overcommit limit
 *    until it is freed.
 *  - Output.  The library never prints, never exits or aborts and never
 *    installs signal handlers (internal invariants are assert()ed unless
 *    built with -DNDEBUG: one that fails is a bug in cagedeform, never a
 *    reaction to input or to a resource running out).  Warnings and notes go to the context's log
 *    callback only; long work reports to the progress callback, which may
 *    cancel it (CD_ERR_CANCELLED).  Callbacks run on the calling thread,
 *    inside the call; the message passed to the log callback is valid only
 *    during the callback.
 *  - Threads.  No global mutable state but one process-wide cache, behind
 *    a mutex: per OpenCL device, one OpenCL context and its programs, built
 *    once and shared by every cd_context on that device.  Different
 *    contexts may be used from different threads at the same time, each
 *    with the objects it works on (tests/test_api.c binds two models on
 *    two threads and checks the results against one after the other).  A context must be used by
 *    one thread at a time, and so must an object while it is modified
 *    (cd_binding_set_triangles, cd_solver_set_handles, cd_solver_solve,
 *    *_destroy).  Read-only calls on a cage or binding (cd_bind on a cage,
 *    evaluate, save, serialize, check, queries) may run on the same object
 *    from several threads at once if each thread passes its own context.
 *    cd_version, cd_status_name and cd_list_devices (with a NULL context or
 *    the thread's own) may be called from any thread at any time.  A context
 *    keeps worker threads (one fewer than the cores; asynchronous signals
 *    blocked) from its first bind or evaluation that uses them until
 *    cd_context_destroy; idle, they sleep.  In a child of fork() a context
 *    made before it runs the host kernels (single precision on a CPU
 *    device) on threads started per call; OpenCL work in such a child is not
 *    supported (the OpenCL runtime's threads are not there either).
 */
#ifndef CAGEDEFORM_H
#define CAGEDEFORM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define CAGEDEFORM_VERSION_MAJOR 0
#define CAGEDEFORM_VERSION_MINOR 2
#define CAGEDEFORM_VERSION_PATCH 0

/* Bytes that always hold a whole error message (cd_last_error, the err of
 * cd_context_create). */
#define CD_ERROR_SIZE 2048
/* Largest vertex or triangle count (indices are int32_t and the library
 * computes 3 x count in them): INT32_MAX / 3. */
#define CD_MAX_COUNT 715827882

/* Run-time version "MAJOR.MINOR.PATCH" of the library actually linked. */
const char *cd_version(void);

typedef enum cd_status {
    CD_OK = 0,
    CD_ERR_ARGUMENT = 1,  /* invalid argument (NULL, bad count, array too small) */
    CD_ERR_INPUT = 2,     /* bad input data: a broken file, cage or handle set */
    CD_ERR_IO = 3,        /* a file could not be read or written */
    CD_ERR_MEMORY = 4,    /* not enough memory (checked before allocating) */
    CD_ERR_DEVICE = 5,    /* OpenCL: no platform/device, kernel build, runtime */
    CD_ERR_SOLVER = 6,    /* CHOLMOD failed (message has its status) */
    CD_ERR_CANCELLED = 7, /* the progress callback asked to stop */
    CD_ERR_INTERNAL = 8
} cd_status;

/* Static name of a status ("ok", "bad input", ...); never NULL ("unknown
 * status" for a value that is not a cd_status). */
const char *cd_status_name(cd_status status);

/* ------------------------------------------------------------------ */
/* Context: backend, precision, device, callbacks, last error.          */

typedef struct cd_context cd_context;

typedef enum cd_backend {
    CD_BACKEND_OPENCL = 0,   /* OpenCL kernels (default) */
    CD_BACKEND_REFERENCE = 1 /* plain double-precision C, no OpenCL */
} cd_backend;

typedef enum cd_precision {
    CD_PRECISION_SINGLE = 0, /* float weights (default) */
    CD_PRECISION_DOUBLE = 1  /* double weights; OpenCL needs cl_khr_fp64 */
} cd_precision;

typedef enum cd_log_level { CD_LOG_INFO = 0, CD_LOG_WARNING = 1 } cd_log_level;

/* Called for warnings (CD_LOG_WARNING: e.g. an inward cage that was
 * flipped, points near the cage surface) and notes (CD_LOG_INFO: e.g. how
 * many pairs took the careful path).  Optional: with no callback nothing is
 * reported, and nothing is ever printed. */
typedef void (*cd_log_fn)(void *user, cd_log_level level, const char *message);
/* Called during long work with done/total in [0,1]; return non-zero to cancel. */
typedef int (*cd_progress_fn)(void *user, const char *what, double fraction);

typedef struct cd_context_options {
    size_t struct_size; /* sizeof(cd_context_options): set by cd_context_options_init */
    cd_backend backend;
    cd_precision precision;
    int device_index; /* index into cd_list_devices order; -1 = first CPU, else first */
    cd_log_fn log;    /* may be NULL */
    void *log_user;
    cd_progress_fn progress; /* may be NULL */
    void *progress_user;
    size_t memory_limit; /* bytes the weights may use; 0 = physical memory */
} cd_context_options;

/* Fills the defaults: struct_size, OpenCL, single precision, device -1, no
 * callbacks, memory_limit 0 (the available memory).  NULL is ignored.
 * Always start from this, so that options added later get their defaults
 * (see "Structs" in the conventions). */
void cd_context_options_init(cd_context_options *options);

/* Creates a context (options NULL: the defaults; the options are copied).
 * OpenCL is set up lazily, on first use, so a bad device shows up there
 * (CD_ERR_DEVICE).  On failure *out is NULL and, if err is not NULL, a
 * message is written to err (err_size bytes at most, NUL-terminated).
 * Errors: CD_ERR_ARGUMENT (out NULL, unknown backend or precision, a
 * struct_size this library does not read), CD_ERR_MEMORY. */
cd_status cd_context_create(const cd_context_options *options, cd_context **out, char *err, size_t err_size);
/* Releases the context and its OpenCL objects.  Objects made with it stay
 * valid (they do not refer to it).  NULL is accepted. */
void cd_context_destroy(cd_context *ctx);
/* Frees the weights' memory the context keeps for its next binding (see
 * Ownership above); its next bind then faults in fresh pages.  NULL is
 * accepted.  Not at the same time as another call on the context. */
void cd_context_trim(cd_context *ctx);

/* Message of the last failed call on this context ("" if none; "no context"
 * for NULL).  Owned by the context: valid until the context is destroyed,
 * overwritten by the next failure. */
const char *cd_last_error(const cd_context *ctx);

/* Writes one line per OpenCL device ("INDEX: PLATFORM / DEVICE (type, fp64)")
 * into buf, a text buffer (see "Text" in the conventions: buf NULL and
 * buf_size 0 only query; *needed, if not NULL, receives the bytes the text
 * needs).  *count (count may be NULL) receives the number of devices; no
 * OpenCL platform installed is CD_OK with 0 devices.  ctx may be NULL (then
 * a failure has no message); it is only used for the message.  Errors:
 * CD_ERR_ARGUMENT (buf too small: truncated text), CD_ERR_DEVICE (the
 * OpenCL platform query failed), CD_ERR_MEMORY. */
cd_status cd_list_devices(cd_context *ctx, char *buf, size_t buf_size, size_t *needed, int *count);

/* Description of the device the context uses (sets it up if needed) into
 * buf, a text buffer as for cd_list_devices.  Errors: CD_ERR_ARGUMENT (NULL
 * ctx, buf too small), CD_ERR_DEVICE (no device, device_index out of range,
 * OpenCL set-up failed), CD_ERR_MEMORY. */
cd_status cd_device_name(cd_context *ctx, char *buf, size_t buf_size, size_t *needed);

/* ------------------------------------------------------------------ */
/* Cage: a closed, edge-manifold, consistently oriented triangle mesh.  */

typedef struct cd_cage cd_cage;

typedef struct cd_cage_report {
    size_t struct_size; /* set by the caller: sizeof(cd_cage_report) */
    int flipped;        /* 1 if the cage was inward and has been reoriented */
    double diagonal;    /* bounding-box diagonal */
    double min_edge;    /* shortest edge */
    double volume;      /* enclosed volume (positive) */
} cd_cage_report;

/* Copies and validates a cage (vertices: vertex_count x 3, triangles:
 * triangle_count x 3; neither is retained).  Refuses (CD_ERR_INPUT, message
 * names the first offending edge or triangle) a cage with fewer
 * than 4 vertices or triangles, an index out of range, a non-finite
 * coordinate, a degenerate, zero-area or duplicate triangle, an open or
 * non-manifold edge, inconsistent orientation, an unused vertex, no extent
 * or zero volume.  A globally inward cage is flipped (report->flipped, and
 * a warning to the log callback).  report (may be NULL) is filled on
 * success.  Other errors: CD_ERR_ARGUMENT (out, vertices or triangles
 * NULL), CD_ERR_MEMORY. */
cd_status cd_cage_create(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                         int64_t triangle_count, cd_cage **out, cd_cage_report *report /* may be NULL */);
void cd_cage_destroy(cd_cage *cage); /* NULL is accepted */
/* Queries (0 / NULL for a NULL cage). */
int64_t cd_cage_vertex_count(const cd_cage *cage);
int64_t cd_cage_triangle_count(const cd_cage *cage);
const double *cd_cage_vertices(const cd_cage *cage);   /* owned by the cage */
const int32_t *cd_cage_triangles(const cd_cage *cage); /* as oriented by the cage */

/* Generalized winding number of the cage at each point (1 inside, 0 outside)
 * with the context's backend.  points: point_count x 3; winding (may be
 * NULL) receives point_count values; *outside_count (may be NULL) counts
 * points below 0.5.  Errors: CD_ERR_ARGUMENT (NULL ctx or cage, NULL points
 * with point_count > 0, point_count < 0), CD_ERR_MEMORY, CD_ERR_DEVICE. */
cd_status cd_cage_winding(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                          double *winding, int64_t *outside_count);

/* ------------------------------------------------------------------ */
/* Binding: mean value coordinates of points with respect to a cage.    */

typedef struct cd_binding cd_binding;

/* Bytes the weights of a binding need (points, rounded up to a multiple of
 * 16, x cage vertices x 4 or 8): what cd_bind checks against the memory
 * limit.  0 for negative counts. */
uint64_t cd_binding_bytes(int64_t point_count, int64_t cage_vertex_count, cd_precision precision);

/* Binds points (point_count x 3, double; cd_bind_f: float) to the cage with
 * the context's backend and precision.  The binding copies the points and
 * the rest cage; neither the points nor the cage are needed afterwards.
 * Checks memory first.  Errors: CD_ERR_ARGUMENT (NULL ctx, cage, points or
 * out; point_count < 1 or too large), CD_ERR_INPUT (a non-finite
 * coordinate; a point farther from the cage's centre than its weights can
 * be stored: CD_FAR_POINT_LIMIT_SINGLE / _DOUBLE cage diagonals),
 * CD_ERR_MEMORY (the message names the bytes needed and the limit),
 * CD_ERR_DEVICE (OpenCL), CD_ERR_CANCELLED (progress callback).  Points
 * outside the cage are bound too (their coordinates are defined; their
 * weights grow with the distance and cancel to a sum of 1, which the
 * stored weights keep to about 1e-3 up to the limit). */
#define CD_FAR_POINT_LIMIT_SINGLE 1e5
#define CD_FAR_POINT_LIMIT_DOUBLE 1e11
cd_status cd_bind(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count, cd_binding **out);
cd_status cd_bind_f(cd_context *ctx, const cd_cage *cage, const float *points, int64_t point_count, cd_binding **out);
void cd_binding_destroy(cd_binding *binding); /* NULL is accepted */

/* Queries (0 / NULL / CD_PRECISION_SINGLE for a NULL binding). */
int64_t cd_binding_point_count(const cd_binding *binding);
/* Points that were within 1e-6 of the cage's bounding-box diagonal of its
 * surface when bound (also reported through the log callback). */
int64_t cd_binding_near_surface_count(const cd_binding *binding);
int64_t cd_binding_cage_vertex_count(const cd_binding *binding);
int64_t cd_binding_cage_triangle_count(const cd_binding *binding);
cd_precision cd_binding_precision(const cd_binding *binding);
/* Rest cage the binding was made with (owned by the binding). */
const double *cd_binding_rest_cage(const cd_binding *binding);
const int32_t *cd_binding_cage_triangles(const cd_binding *binding);
/* Rest points (owned by the binding). */
const double *cd_binding_rest_points(const cd_binding *binding);

/* Optional model triangles kept with the binding (saved in bind files so
 * `apply` can write a mesh without the model).  Copied; replaces earlier
 * ones; triangle_count 0 removes them (triangles may then be NULL).
 * Errors: CD_ERR_ARGUMENT (NULL binding, NULL triangles with a count,
 * negative count), CD_ERR_INPUT (an index outside 0..point_count-1),
 * CD_ERR_MEMORY. */
cd_status cd_binding_set_triangles(cd_context *ctx, cd_binding *binding, const int32_t *triangles,
                                   int64_t triangle_count);
/* The kept triangles (NULL and 0 if none; owned by the binding).
 * triangle_count may be NULL. */
const int32_t *cd_binding_triangles(const cd_binding *binding, int64_t *triangle_count);

/* Weights of one point: cage_vertex_count values (summing to 1) into row
 * (row_capacity values).  ctx may be NULL (only used for the message).
 * Errors: CD_ERR_ARGUMENT (NULL binding or row, a point outside
 * 0..point_count-1, a row shorter than cage_vertex_count). */
cd_status cd_binding_weights(cd_context *ctx, const cd_binding *binding, int64_t point, double *row,
                             size_t row_capacity);

/* Checks a deformed cage against the bound one: vertex count, finite
 * coordinates and, if triangles is not NULL, the same triangles (either
 * winding).  Errors: CD_ERR_ARGUMENT (NULL binding or cage_vertices),
 * CD_ERR_INPUT (the message says what differs). */
cd_status cd_binding_check_cage(cd_context *ctx, const cd_binding *binding, const double *cage_vertices,
                                int64_t vertex_count, const int32_t *triangles, int64_t triangle_count);

/* Deformed points for a deformed cage into the caller's out (point_count x
 * 3 doubles, or floats for cd_evaluate_f and cd_evaluate_ff; out_capacity
 * in values).  deformed_cage holds cage_vertex_count x 3 coordinates
 * (doubles; floats for cd_evaluate_ff), deformed_len says how many values
 * the caller's array has: fewer than cage_vertex_count x 3 is
 * CD_ERR_ARGUMENT (more is accepted, the rest is not read).  Evaluated as
 * V + W (P* - P) with the context's backend (float cages are widened to
 * double first, so cd_evaluate_ff equals cd_evaluate_f on the same values).
 * Errors: CD_ERR_ARGUMENT (NULL ctx, binding, cage or out; deformed_len or
 * out_capacity too small: nothing written), CD_ERR_INPUT (a non-finite cage
 * coordinate), CD_ERR_MEMORY, CD_ERR_DEVICE. */
cd_status cd_evaluate(cd_context *ctx, const cd_binding *binding, const double *deformed_cage, size_t deformed_len,
                      double *out, size_t out_capacity);
cd_status cd_evaluate_f(cd_context *ctx, const cd_binding *binding, const double *deformed_cage, size_t deformed_len,
                        float *out, size_t out_capacity);
cd_status cd_evaluate_ff(cd_context *ctx, const cd_binding *binding, const float *deformed_cage, size_t deformed_len,
                         float *out, size_t out_capacity);

/* Several frames in one pass over the weights (a matrix-matrix product):
 * cages holds frame_count deformed cages one after the other (each
 * cage_vertex_count x 3; doubles, floats for cd_evaluate_batch_ff) in
 * cages_len values at least frame_count x cage_vertex_count x 3; out
 * receives frame_count x point_count x 3 floats (capacity in values).
 * Results equal cd_evaluate_f frame by frame (to float rounding).
 * frame_count 0 does nothing.  Errors: as cd_evaluate; CD_ERR_ARGUMENT
 * also for frame_count < 0. */
cd_status cd_evaluate_batch(cd_context *ctx, const cd_binding *binding, int64_t frame_count, const double *cages,
                            size_t cages_len, float *out, size_t out_capacity);
cd_status cd_evaluate_batch_ff(cd_context *ctx, const cd_binding *binding, int64_t frame_count, const float *cages,
                               size_t cages_len, float *out, size_t out_capacity);

/* Bind files (format in README "Bind file"), from a path or from memory.
 * Save is atomic: the file appears whole or not at all.  Load and
 * deserialize make a new binding (*out, NULL on failure); they refuse a
 * file or buffer that is not a bind file, truncated, longer than its
 * header says, corrupted (checksum), of another format version or
 * inconsistent: CD_ERR_INPUT.  Errors otherwise: CD_ERR_ARGUMENT (NULL
 * binding, path, buffer or out), CD_ERR_IO (a file cannot be opened, read
 * or written, or save's path is a directory), CD_ERR_MEMORY (as cd_bind). */
cd_status cd_binding_save(cd_context *ctx, const cd_binding *binding, const char *path);
cd_status cd_binding_load(cd_context *ctx, const char *path, cd_binding **out);
/* Bytes cd_binding_serialize needs (the size of the bind file; 0 for
 * NULL), then serialize into a caller buffer of buffer_size bytes: a
 * smaller buffer is CD_ERR_ARGUMENT and nothing is written.  The bytes are
 * those cd_binding_save writes. */
uint64_t cd_binding_serialized_size(const cd_binding *binding);
cd_status cd_binding_serialize(cd_context *ctx, const cd_binding *binding, void *buffer, size_t buffer_size);
cd_status cd_binding_deserialize(cd_context *ctx, const void *buffer, size_t size, cd_binding **out);

/* ------------------------------------------------------------------ */
/* Cage solver: Laplacian least squares / ARAP from handle targets.     */

typedef struct cd_solver cd_solver;

typedef enum cd_laplacian { CD_LAPLACIAN_UNIFORM = 0, CD_LAPLACIAN_COTAN = 1 } cd_laplacian;
typedef enum cd_method { CD_METHOD_LAPLACIAN = 0, CD_METHOD_ARAP = 1 } cd_method;

typedef struct cd_solver_options {
    size_t struct_size; /* sizeof(cd_solver_options): set by cd_solver_options_init */
    cd_method method;
    cd_laplacian laplacian;
    double weight;         /* handle weight w (penalty form); default 1 */
    int exact;             /* 1: handles met exactly (unknowns eliminated) */
    int arap_iterations;   /* ARAP: most iterations per solve; default 10 */
    double arap_tolerance; /* ARAP: stop when relative change < this; default 1e-6 */
} cd_solver_options;

/* Fills the defaults (Laplacian, uniform, weight 1, penalty form, 10 ARAP
 * iterations, tolerance 1e-6).  NULL is ignored. */
void cd_solver_options_init(cd_solver_options *options);

/* Builds and factors the system for this cage and handle set (0-based
 * indices, no repeats, at least one; copied).  options NULL: the defaults.
 * The solver copies what it needs from the cage.  Errors: CD_ERR_ARGUMENT
 * (NULL cage, handles or out; handle_count < 1; an invalid option),
 * CD_ERR_INPUT (a handle out of range or repeated, a cage component
 * without a handle), CD_ERR_SOLVER (CHOLMOD failed), CD_ERR_MEMORY. */
cd_status cd_solver_create(cd_context *ctx, const cd_cage *cage, const int32_t *handles, int64_t handle_count,
                           const cd_solver_options *options, cd_solver **out);
void cd_solver_destroy(cd_solver *solver); /* NULL is accepted */
/* Replaces the handle set: numeric refactorisation, symbolic analysis
 * reused.  Errors as cd_solver_create; on failure the solver keeps its
 * previous handles and stays usable. */
cd_status cd_solver_set_handles(cd_context *ctx, cd_solver *solver, const int32_t *handles, int64_t handle_count);
/* targets: handle_count x 3 (in the order of the handle set) in an array of
 * targets_len values; out: the caller's cage_vertex_count x 3 doubles
 * (capacity in values).  Errors: CD_ERR_ARGUMENT (NULL solver, targets or
 * out; targets_len or out too small: nothing written), CD_ERR_INPUT (a
 * non-finite target), CD_ERR_SOLVER. */
cd_status cd_solver_solve(cd_context *ctx, cd_solver *solver, const double *targets, size_t targets_len, double *out,
                          size_t out_capacity);
/* Handles of the current set (0 for NULL): targets hold 3 values each. */
int64_t cd_solver_handle_count(const cd_solver *solver);
/* Counters: numeric factorisations and symbolic analyses done so far (0 for
 * NULL). */
int cd_solver_factorization_count(const cd_solver *solver);
int cd_solver_analysis_count(const cd_solver *solver);
/* ARAP: iterations used by the last solve. */
int cd_solver_last_iterations(const cd_solver *solver);

/* ------------------------------------------------------------------ */
/* Meshes from and to OBJ files (the CLI's file layer).                 */

typedef struct cd_mesh cd_mesh;

/* Reads an OBJ; polygons are fan-triangulated; vertex order is kept.
 * Errors name the file and line: CD_ERR_ARGUMENT (NULL path or out),
 * CD_ERR_IO (cannot read), CD_ERR_INPUT (malformed), CD_ERR_MEMORY. */
cd_status cd_mesh_load_obj(cd_context *ctx, const char *path, cd_mesh **out);
void cd_mesh_destroy(cd_mesh *mesh); /* NULL is accepted */
/* Queries (0 / NULL for NULL); the arrays belong to the mesh. */
int64_t cd_mesh_vertex_count(const cd_mesh *mesh);
int64_t cd_mesh_triangle_count(const cd_mesh *mesh);
const double *cd_mesh_vertices(const cd_mesh *mesh);
const int32_t *cd_mesh_triangles(const cd_mesh *mesh);
/* Writes the mesh with new vertex positions (vertex_count x 3 in an array of
 * positions_len values; NULL: its own), keeping texture coordinates, groups
 * and materials of the input; normals are recomputed (as cd_mesh_normals)
 * if the input had normals.  Atomic (temporary + rename).  Errors:
 * CD_ERR_ARGUMENT (NULL mesh or path, positions_len too small, a
 * non-finite position), CD_ERR_IO, CD_ERR_MEMORY. */
cd_status cd_mesh_save_obj(cd_context *ctx, const cd_mesh *mesh, const double *positions, size_t positions_len,
                           const char *path);
/* Unit vertex normals, area-weighted: each polygon of the mesh adds its
 * vector area (the sum of its fan triangles' cross products) to each of its
 * vertices; a vertex of no polygon or of zero total area gets 0 0 0.  These
 * are the normals cd_mesh_save_obj writes.  positions as for
 * cd_mesh_save_obj (NULL: the mesh's own); normals receives vertex_count x
 * 3 doubles (capacity in values).  Errors: CD_ERR_ARGUMENT (NULL mesh or
 * normals, an array too small: nothing written), CD_ERR_MEMORY. */
cd_status cd_mesh_normals(cd_context *ctx, const cd_mesh *mesh, const double *positions, size_t positions_len,
                          double *normals, size_t normals_capacity);
/* The same from arrays (triangles only): vertices vertex_count x 3,
 * triangles triangle_count x 3.  Errors: CD_ERR_ARGUMENT (a NULL array with
 * a count, a negative or too large count, capacity too small), CD_ERR_INPUT
 * (an index out of range, a non-finite vertex). */
cd_status cd_vertex_normals(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                            int64_t triangle_count, double *normals, size_t normals_capacity);
/* Writes a plain mesh (v and f lines only) from arrays.  Atomic.  Errors:
 * CD_ERR_ARGUMENT (NULL path, a NULL array with a count, a negative count,
 * a non-finite vertex, an index out of range), CD_ERR_IO, CD_ERR_MEMORY. */
cd_status cd_write_obj(cd_context *ctx, const char *path, const double *vertices, int64_t vertex_count,
                       const int32_t *triangles, int64_t triangle_count);

/* ------------------------------------------------------------------ */
/* Automatic cages (section owned by src/autocage*.c).                  */

/* A tight cage made from any triangle soup (holes, many pieces, non-manifold
 * edges, duplicate faces; triangles may even be absent: a point cloud).
 * The result is closed, 2-manifold, outward oriented, free of
 * self-intersections, has at most max_triangles triangles, and every model
 * vertex is inside it (winding number 1) at a distance of at least
 * margin x (bounding-box diagonal) from its surface.  Deterministic: the
 * same input and options give the same cage. */
typedef struct cd_autocage_options {
    size_t struct_size;    /* sizeof(cd_autocage_options): set by cd_autocage_options_init */
    int64_t max_triangles; /* most cage triangles; default 300; at least 12 */
    double margin;         /* clearance, relative to the model's bounding-box diagonal; default 0.01 */
    int resolution;        /* voxels on the longest axis; 0 (default) = chosen from the budget */
    double closing;        /* holes and gaps narrower than about 2 x closing x diagonal are closed;
                              < 0 (default) = automatic (as little as the budget allows) */
} cd_autocage_options;

void cd_autocage_options_init(cd_autocage_options *options);

typedef struct cd_autocage_report {
    size_t struct_size; /* set by the caller: sizeof(cd_autocage_report) */
    int64_t triangle_count, vertex_count;
    int64_t components;   /* connected pieces of the cage */
    int64_t genus;        /* total genus (handles) of the cage */
    int resolution;       /* voxels on the longest axis actually used */
    int attempts;         /* 1 unless holes had to be closed further to meet the budget */
    int fallback_box;     /* 1 if the budget could only be met by the bounding box */
    double diagonal;      /* model bounding-box diagonal */
    double margin;        /* clearance enforced (absolute) */
    double closing;       /* closing radius used (absolute) */
    double min_clearance; /* smallest distance of a model vertex to the cage (absolute) */
    double max_distance;  /* largest distance from the cage surface to the model (absolute) */
    double mean_distance; /* area-weighted mean distance from the cage surface to the model */
    double cage_volume;
    double model_volume;    /* the model's enclosed volume if it is closed, else its voxel volume */
    int model_volume_voxel; /* 1 if model_volume is a voxel estimate */
    double volume_ratio;    /* cage_volume / model_volume */
    int64_t outside_count;  /* model vertices outside the cage (winding < 0.5): 0 for cd_autocage */
    double seconds;         /* total time */
    double seconds_voxels, seconds_decimation, seconds_validation;
} cd_autocage_report;

/* Makes a cage for the model.  On success *cage_vertices (x y z per vertex)
 * and *cage_triangles (3 indices each, outward) are allocated by the
 * library and belong to the caller, who frees them with cd_free; on failure
 * they are NULL.  options and report may be NULL.  Distances in the report
 * are measured to the model's vertices (and to points sampled on model
 * triangles longer than the margin). */
cd_status cd_autocage(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                      int64_t triangle_count, const cd_autocage_options *options, double **cage_vertices,
                      int64_t *cage_vertex_count, int32_t **cage_triangles, int64_t *cage_triangle_count,
                      cd_autocage_report *report);

/* Measures any closed cage against a model, e.g. a published one to compare
 * with: fills the report's counts, components, genus, min_clearance (over
 * all model vertices, inside or not), max/mean_distance, volumes and ratio
 * (model volume exact if the model is closed, else a voxel estimate),
 * outside_count and seconds; diagonal is the model's.  Distances here are to
 * the model vertices only. */
cd_status cd_autocage_measure(cd_context *ctx, const double *vertices, int64_t vertex_count, const int32_t *triangles,
                              int64_t triangle_count, const double *cage_vertices, int64_t cage_vertex_count,
                              const int32_t *cage_triangles, int64_t cage_triangle_count, cd_autocage_report *report);

/* Frees memory the library allocated for the caller (NULL is accepted). */
void cd_free(void *p);

/* ------------------------------------------------------------------ */
/* Streamed evaluation: no dense weight matrix.                         */

/* Bytes of weights the context allows (its memory_limit, else the memory
 * available now; 0 if unknown).  A dense binding larger than this is what
 * cd_bind refuses and what cd_evaluate_streamed avoids. */
uint64_t cd_memory_limit(const cd_context *ctx);

/* A block of streamed positions: points [first_point, first_point +
 * point_count) of frames [first_frame, first_frame + frame_count).
 * positions (float) or positions_d (double, when asked for) holds
 * frame_count x point_count x 3 values, frame after frame; the other is
 * NULL.  Valid only during the sink call. */
typedef struct cd_stream_block {
    int64_t first_point;
    int64_t point_count;
    int64_t first_frame;
    int64_t frame_count;
    const float *positions;
    const double *positions_d;
} cd_stream_block;

/* Receives each block; returns 0 to go on, non-zero to stop (the call then
 * fails with CD_ERR_IO naming the block). */
typedef int (*cd_stream_sink)(void *user, const cd_stream_block *block);

/* Deformed positions of points (point_count x 3) bound to cage, for
 * frame_count deformed cages (cages: frame_count x cage vertices x 3,
 * cages_len values),
 * without the weight matrix: the points are bound tile by tile with the
 * context's backend and precision (the same computation as cd_bind, so the
 * results equal cd_bind + cd_evaluate_batch, or cd_evaluate with
 * double_output, to float rounding), each tile's weights multiplied by all
 * frames (in chunks), handed to the sink and dropped.  Memory: a tile of
 * weights (at most 96 MiB, and an eighth of cd_memory_limit) plus the tile's
 * positions for a chunk of frames.  Every point of every frame is delivered
 * exactly once, tiles in order.  Errors: CD_ERR_ARGUMENT (NULL ctx, cage,
 * points, cages or sink; point_count < 1, frame_count < 1, cages_len too
 * short), CD_ERR_INPUT (a
 * non-finite point or cage coordinate, a point beyond cd_bind's far limit),
 * CD_ERR_MEMORY, CD_ERR_DEVICE, CD_ERR_CANCELLED (progress callback),
 * CD_ERR_IO (the sink stopped). */
cd_status cd_evaluate_streamed(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                               int64_t frame_count, const double *cages, size_t cages_len, int double_output,
                               cd_stream_sink sink, void *user);
/* Points per tile cd_evaluate_streamed would use (0 for bad arguments). */
int64_t cd_stream_tile_points(const cd_context *ctx, int64_t point_count, int64_t cage_vertex_count);

/* ------------------------------------------------------------------ */
/* Handle-space bindings: the model's response to handle targets.       */

/* With a linear cage solver (Laplacian least squares: uniform or cotan,
 * penalty or exact) the deformed model is affine in the handle targets:
 * V*(u) = B + (W R)(u - u0), where R is the cage's response to the handle
 * coordinates and B the model for the rest targets u0.  A handle-space
 * binding keeps B and W R (points x handle coordinates; one field per handle
 * when the responses separate per coordinate, as the Laplacian's do), so a
 * pose costs points x handles instead of points x cage vertices, and the
 * binding is small (the full dragon with 12 handles: a 53 MB file, not 9.9 GB). */
typedef struct cd_handle_binding cd_handle_binding;

/* Binds points (point_count x 3) for the handle set (0-based cage vertex
 * indices, no repeats; copied) and the solver options (NULL: defaults;
 * fixed in the binding), computed streamed: tile by tile through
 * cd_evaluate_streamed, never the weight matrix.  Errors: CD_ERR_ARGUMENT
 * (NULL ctx, cage, points, handles or out; no points or handles; ARAP, which
 * is not affine in the targets), CD_ERR_INPUT (a handle out of range or
 * repeated, a non-finite point), CD_ERR_SOLVER, CD_ERR_MEMORY,
 * CD_ERR_DEVICE, CD_ERR_CANCELLED. */
cd_status cd_bind_handles(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                          const int32_t *handles, int64_t handle_count, const cd_solver_options *options,
                          cd_handle_binding **out);
void cd_handle_binding_destroy(cd_handle_binding *binding); /* NULL is accepted */

/* Queries (0 / NULL for NULL; arrays owned by the binding). */
int64_t cd_handle_binding_point_count(const cd_handle_binding *binding);
int64_t cd_handle_binding_handle_count(const cd_handle_binding *binding);
const int32_t *cd_handle_binding_handles(const cd_handle_binding *binding); /* in bind order */
int64_t cd_handle_binding_cage_vertex_count(const cd_handle_binding *binding);
int64_t cd_handle_binding_cage_triangle_count(const cd_handle_binding *binding);
const double *cd_handle_binding_rest_cage(const cd_handle_binding *binding);
const int32_t *cd_handle_binding_cage_triangles(const cd_handle_binding *binding);
const double *cd_handle_binding_rest_points(const cd_handle_binding *binding);
/* The solver options it was made with (method Laplacian; defaults for NULL). */
void cd_handle_binding_solver(const cd_handle_binding *binding, cd_solver_options *options);
/* 1 if the responses separate per coordinate (one field per handle). */
int cd_handle_binding_separable(const cd_handle_binding *binding);
/* The response fields, point by point: handle_count floats per point
 * (separable: the displacement of each coordinate per unit of the same
 * coordinate of handle k) or 9 x handle_count (general: for handle
 * coordinate k = 3 h + j, the x y z displacement per unit); *base (may be
 * NULL) receives the model for the rest targets (point_count x 3). */
const float *cd_handle_binding_responses(const cd_handle_binding *binding, const double **base);

/* Model triangles kept with the binding (as cd_binding_set_triangles). */
cd_status cd_handle_binding_set_triangles(cd_context *ctx, cd_handle_binding *binding, const int32_t *triangles,
                                          int64_t triangle_count);
const int32_t *cd_handle_binding_triangles(const cd_handle_binding *binding, int64_t *triangle_count);

/* The model for handle targets: handles (count indices, the bound set in any
 * order) and targets (count x 3); out: point_count x 3 doubles (floats for
 * _f), capacity in values.  Errors: CD_ERR_ARGUMENT (NULL argument, out too
 * small: nothing written), CD_ERR_INPUT (another handle set: the message
 * names the handle that differs and the bound set; a non-finite target),
 * CD_ERR_MEMORY. */
cd_status cd_handle_binding_pose(cd_context *ctx, const cd_handle_binding *binding, const int32_t *handles,
                                 const double *targets, int64_t count, double *out, size_t out_capacity);
cd_status cd_handle_binding_pose_f(cd_context *ctx, const cd_handle_binding *binding, const int32_t *handles,
                                   const double *targets, int64_t count, float *out, size_t out_capacity);

/* Handle-space bind files (format version 2, README "Bind file"; save is
 * atomic).  cd_binding_load refuses them, naming this call; this call
 * refuses weight bind files (version 1), naming cd_binding_load.  Errors as
 * cd_binding_save / cd_binding_load. */
cd_status cd_handle_binding_save(cd_context *ctx, const cd_handle_binding *binding, const char *path);
cd_status cd_handle_binding_load(cd_context *ctx, const char *path, cd_handle_binding **out);

typedef enum cd_bind_kind {
    CD_BIND_KIND_WEIGHTS = 1, /* a cd_binding (format version 1) */
    CD_BIND_KIND_HANDLES = 2  /* a cd_handle_binding (format version 2) */
} cd_bind_kind;
/* What the bind file at path holds (from its header only).  Errors:
 * CD_ERR_ARGUMENT (NULL path or kind), CD_ERR_IO (cannot read),
 * CD_ERR_INPUT (not a bind file, an unknown version). */
cd_status cd_bind_file_kind(cd_context *ctx, const char *path, cd_bind_kind *kind);

/* ------------------------------------------------------------------ */
/* Bind timings: where the time of a bind went (src/bind/binding.c).    */
/* The library measures and never prints; a program reports them.       */

typedef enum cd_kernel_cache {
    CD_KERNELS_NOT_BUILT = 0, /* no kernels built in this call: built by an earlier call on the
                                 context, or the reference backend */
    CD_KERNELS_CACHED = 1,    /* loaded from the OpenCL implementation's cache (PoCL: its kernel
                                 cache was warm; nothing was written to it) */
    CD_KERNELS_BUILT = 2,     /* compiled in this call (PoCL wrote its kernel cache: it was cold,
                                 disabled, or another process wrote it at the same time) */
    CD_KERNELS_UNKNOWN = 3    /* built or loaded: this implementation's cache cannot be inspected */
} cd_kernel_cache;

/* Seconds of wall time (monotonic clock) spent by the cd_bind / cd_bind_f
 * call that made the binding, by phase.  The one-time costs of a context
 * (device, kernels) appear in the first bind that needs them, 0 later.
 * total = device + kernels + bind, and bind = prepare + kernel + careful +
 * normalize (to rounding): bind is the per-bind work, what a benchmark
 * that binds on a warm context measures. */
typedef struct cd_bind_timings {
    size_t struct_size; /* set by the caller: sizeof(cd_bind_timings) */
    double total;       /* the whole call */
    double device;      /* OpenCL platform, device, context and queue set-up */
    double kernels;     /* building the bind kernels and their first run on one tile
                                   (where PoCL compiles each kernel for the device) */
    cd_kernel_cache kernel_cache;
    double bind;               /* the bind proper: all of the call but device and kernels */
    double prepare;            /* input checks, copies of points and cage, cage geometry, and the
                                   rest of the call outside the backend */
    double kernel;             /* the MVC pass over all pairs, with its buffers (OpenCL) or the
                                   whole double-precision bind (reference backend) */
    double careful;            /* the careful host path: hard pairs in double/quad precision,
                                   points on the cage recomputed whole */
    double normalize;          /* normalisation, points well outside recomputed in double, release
                                   of the device buffers */
    int64_t pairs;             /* points x cage triangles */
    int64_t careful_pairs;     /* pairs that took the careful path */
    int64_t recomputed_points; /* points recomputed whole on the host (on the cage, far outside) */
} cd_bind_timings;

/* Copies the timings of the bind that made the binding into *timings
 * (cd_bind_timings t = {sizeof t}; struct_size as for every report struct,
 * see Structs above).  A binding loaded from a file or deserialized has all
 * times and counts 0.  ctx may be NULL (only used for the message).
 * Errors: CD_ERR_ARGUMENT (NULL binding or timings, struct_size out of
 * range). */
cd_status cd_binding_timings(cd_context *ctx, const cd_binding *binding, cd_bind_timings *timings);

/* Which bound points lie outside the bound cage: exactly the points
 * cd_cage_winding counts for the binding's rest points and cage with this
 * context's backend (winding number below 0.5, and not within 1e-6 of the
 * cage's diagonal of its surface), for a fraction of its cost: an OpenCL
 * bind of a cage that is one connected surface without self-intersections
 * already knows the side of most points from the sign of their weights'
 * sum (src/bind/outside.c says why), so only the points it leaves in doubt
 * get a winding number; bindings of other cages, of the reference backend
 * or read from files get one for every point.  *outside_count receives the
 * count; *winding_points (may be NULL) how many points needed a winding
 * number; outside (may be NULL) receives point_count flags, 1 = outside
 * (outside_capacity bytes).  Errors: CD_ERR_ARGUMENT (NULL ctx, binding or
 * outside_count; outside shorter than point_count), CD_ERR_MEMORY,
 * CD_ERR_DEVICE. */
cd_status cd_binding_outside(cd_context *ctx, const cd_binding *binding, int64_t *outside_count,
                             int64_t *winding_points, unsigned char *outside, size_t outside_capacity);

/* ------------------------------------------------------------------ */
/* Bind files without the weight matrix.                                */

/* What cd_bind_save_streamed did (struct_size as for every report struct). */
typedef struct cd_bind_save_report {
    size_t struct_size;         /* set by the caller: sizeof(cd_bind_save_report) */
    int64_t tile_points;        /* points bound at a time (cd_stream_tile_points) */
    int64_t outside_count;      /* points outside the cage, as cd_binding_outside counts them */
    int64_t winding_points;     /* points that needed a winding number for that */
    int64_t near_surface_count; /* as cd_binding_near_surface_count */
    uint64_t file_bytes;        /* the size of the file (cd_binding_serialized_size) */
    double write_seconds;       /* of the call: rows into the file, the file finished */
    double outside_seconds;     /* of the call: the outside test (cd_binding_outside) of each tile */
    cd_bind_timings timings;    /* the tiles' binds added up as one bind's steps; total: the whole call,
                                   bind: all of it but device, kernels, writing and the outside test */
} cd_bind_save_report;

/* Binds points (point_count x 3) to cage and writes the bind file at path
 * without ever holding the weight matrix: the points are bound tile by tile
 * into two reused tiles (as cd_evaluate_streamed binds them: the same
 * weights as cd_bind) and a second thread writes each tile's rows to the
 * file while the next one is bound; files of 64 MB and more bypass the page cache where the
 * file system allows it.  The file is byte for byte the one cd_bind,
 * cd_binding_set_triangles (model_triangles: model_triangle_count x 3
 * point indices, NULL with count 0 for none) and cd_binding_save write, and
 * appears whole or not at all.  Memory: two tiles of weights (each at most
 * 96 MiB and an eighth of cd_memory_limit), however large the file.  Progress is
 * reported as "bind".  report may be NULL.  Errors: CD_ERR_ARGUMENT (NULL
 * ctx, cage, points or path; point_count out of range; model_triangles NULL
 * with a count; report->struct_size out of range), CD_ERR_INPUT (a
 * non-finite point or one beyond cd_bind's far limit, a model triangle
 * index out of range), CD_ERR_MEMORY, CD_ERR_DEVICE, CD_ERR_CANCELLED,
 * CD_ERR_IO (the file cannot be written). */
cd_status cd_bind_save_streamed(cd_context *ctx, const cd_cage *cage, const double *points, int64_t point_count,
                                const int32_t *model_triangles, int64_t model_triangle_count, const char *path,
                                cd_bind_save_report *report);

/* ------------------------------------------------------------------ */
/* Version 0.2 API ends here.                                           */

#ifdef __cplusplus
}
#endif
#endif /* CAGEDEFORM_H */
