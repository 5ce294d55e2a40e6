/* Shared parts of the benchmark binaries (bench/bench_common.c, linked into
 * every bench/bench_*.c with tests/geometry.c): statistics, peak memory, the
 * benchmark cases (real models from ../shared/data when present, generated
 * geometry otherwise), enclosing cages, handles, checks, JSON helpers. */
#ifndef CD_BENCH_COMMON_H
#define CD_BENCH_COMMON_H
/* limits.h's loops are static: every binary uses a different part of them */
#pragma GCC diagnostic ignored "-Wunused-function"
#include "cagedeform.h"
#include "limits.h"
#include "../tests/geometry.h"
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
/* Values in a deformed cage of binding b (arrays sized from the binding). */
#ifndef CAGE_LEN
#define CAGE_LEN(b) (3 * (size_t)cd_binding_cage_vertex_count(b))
/* the same for solver targets and mesh positions */
#define TARGETS_LEN(s) (3 * (size_t)cd_solver_handle_count(s))
#define MESH_LEN(m) (3 * (size_t)cd_mesh_vertex_count(m))
#endif

/* ------------------------------------------------------------------ */
/* Statistics and memory                                                */

typedef struct {
    double min, median, max;
    int n;
} bstats;

int bench_cmp_double(const void *a, const void *b);

/* Median (mean of the two middle values for even n), min and max; t is sorted. */
bstats bench_stats(double *t, int n);

/* Peak resident memory of this process so far, MB (getrusage ru_maxrss). */
double bench_peak_mb(void);

void *bench_alloc(size_t bytes);

cd_context *bench_context(cd_backend backend, cd_precision precision);

/* Untimed frames before a per-frame timing (up to 100, or 150 ms; at least
 * one): the steady state of an animation, as the read probe's best trial
 * is its steady state.  Frames that follow other work run slower: here a
 * 63 MB frame after the read probe took 3.5-5 ms at first and 1.3-1.5 ms
 * from about the 8th on (2 threads; the 20th on one thread), as the caches
 * come to hold more of it. */
void bench_warm_frames(cd_context *ctx, const cd_binding *b, const double *cage, double *out);

void bench_die(cd_context *ctx, const char *what);

/* Threads the OpenCL device and the limits use: POCL_MAX_PTHREAD_COUNT when
 * set (run.sh sets it per process), else the online cores. */
int bench_threads(void);

/* Floating-point operations per (point, triangle) pair of the float bind
 * kernel, counted from kernels/mvc.cl (add, sub, mul, div, sqrt = 1; an
 * fma = 2; min, max, compares and selects not counted): vectors a_k 9,
 * c_k 27, |c_k| 18, a_k.a_k+1 15, three angles 51, theta/(2|c|) 6, m 15,
 * det 5, min |a_k|^2 15, 1/det 1, weights 18, hard-pair test 4,
 * accumulation 3.  The bind's share of the FMA peak is pairs/s x this;
 * with 7 divisions and 3 square roots per pair, ~50% is about the most a
 * CPU can reach. */
#define BENCH_BIND_FLOP_PER_PAIR 187.0

/* Bytes one cd_evaluate frame of a single-precision binding moves: every
 * weight, the rest points read (3 doubles a point) and the output written
 * (3 doubles a point).  Interpolation GB/s and their fractions of the read
 * bandwidth count all of it, measured for a buffer of that size. */
double bench_frame_bytes(int64_t points, int32_t cage_vertices);

/* ------------------------------------------------------------------ */
/* Checks: a wrong result is counted, printed and written to the JSON;  */
/* the binary then exits 1.  Times never fail anything.                 */

extern int bench_failures; /* wrong results so far */

int bench_check(int ok, const char *where, const char *what, double value, double limit);

/* ------------------------------------------------------------------ */
/* Geometry                                                             */

void bench_bbox(const double *p, int64_t n, double lo[3], double hi[3]);

double bench_diagonal(const double *p, int64_t n);

/* The generated cages: "cube" (12 triangles), "prismL" (the 44-triangle
 * 11-sided prism subdivided L times: 44, 176, 704, 2816, 11264 triangles),
 * "icoL" (icosphere, 20 * 4^L).  Unit size: prism radius 1, half height 1. */
test_mesh bench_unit_cage(const char *spec);

/* Scales a unit cage to enclose points (bounding box lo..hi): the prism's
 * axis along the longest side of the box; the 11-gon's inscribed circle,
 * stretched to an ellipse, contains the box's cross-section (radius factor
 * sqrt(2) / cos(pi/11)); 5% margin.  Cube and icosphere: enclosing box /
 * sphere.  Returns the time taken in ms. */
void bench_fit_cage(test_mesh *cage, const char *spec, const double lo[3], const double hi[3]);

/* The same for a unit prism of `sides` sides (geom_prism_cage, radius 1, half
 * height 1, maybe subdivided): inscribed radius cos(pi / sides).  Returns
 * the prism's axis (0, 1, 2: the box's longest side). */
int bench_fit_prism(test_mesh *cage, int sides, const double lo[3], const double hi[3]);

/* n points uniformly inside the unit cage `spec` (prism, cube or icosphere:
 * a squashed ball), deterministic. */
double *bench_points_in(const char *spec, int64_t n, unsigned seed);
/* The same inside the unit prism of `sides` sides (what "prism" specs use, 11 sides). */
double *bench_points_in_prism(int sides, int64_t n, unsigned seed);

/* Farthest-point sampling from vertex 0: h well spread handle vertices. */
void bench_spread_handles(const double *v, int32_t n, int h, int32_t *handles);

/* Handle targets of frame f: rest positions plus a smooth swirl of ~5% of
 * the cage diagonal. */
void bench_frame_targets(const double *v, const int32_t *handles, int h, int f, double diag, double *u);

/* ------------------------------------------------------------------ */
/* Cases                                                                */

/* One benchmark case.  model: a path under the data directory (".gz" is
 * decompressed first) or NULL; cage: a path under the data directory, or a
 * generated cage spec fitted around the model; deformed: a published
 * deformed cage or NULL.  Without the data directory a case runs on
 * generated points (gen_points inside the generated cage gen_cage). */
typedef struct {
    const char *name;
    const char *label; /* for tables */
    const char *model;
    const char *cage;
    const char *deformed;
    int sub_quick, sub_full; /* vertex subsample: every k-th vertex */
    int in_quick;            /* part of the quick run */
    int64_t gen_points;
    const char *gen_cage;
    const char *note;
} bench_case_def;

extern const bench_case_def bench_cases[];
extern const int bench_case_count;

typedef struct {
    const bench_case_def *def;
    int real; /* from the data directory */
    char model_desc[256], cage_desc[256];
    double *points; /* n x 3 */
    int64_t n, model_vertices, model_triangles;
    int subsample;
    test_mesh cage;
    double *deformed; /* published deformed cage or NULL */
    double cage_ms;   /* time to make (generate + fit) or read the cage */
    double load_ms;
    double diag;  /* cage bounding-box diagonal */
    double scale; /* max(diag, largest |coordinate|): tolerance unit */
} bench_case;

/* Data directory: $CD_BENCH_DATA, else ../shared/data relative to the
 * working directory (the repository root), if it has a README.md. */
const char *bench_data_dir(void);

int bench_file_exists(const char *path);

/* Loads an OBJ (".gz": decompressed to a temporary file with gzip -dc). */
cd_mesh *bench_load_obj(cd_context *ctx, const char *path);

const bench_case_def *bench_find_case(const char *name);

/* Makes the points and the cage of a case.  force_sub > 0 overrides the
 * subsample. */
bench_case bench_make_case(cd_context *ctx, const bench_case_def *def, int full, int force_sub);

void bench_free_case(bench_case *c);

/* Indices of an evenly spread sample of k of n points. */
int64_t *bench_sample(int64_t n, int64_t k);

/* Largest weight difference between a binding and a reference binding of
 * the sample points idx (in order). */
double bench_weight_diff(const cd_binding *b, const cd_binding *ref, const int64_t *idx, int64_t k);

/* ------------------------------------------------------------------ */
/* Limits file (bench_limits JSON) and JSON output                      */

typedef struct {
    double read_gbs, fma_gflops; /* the limits: read bandwidth of the largest buffer, FMA peak */
    int threads, ok;
    int curve_n; /* read bandwidth against buffer size */
    double curve_mb[16], curve_gbs[16];
} bench_limits_t;

/* Reads a bench_limits JSON file (flat scan: "read_gbs", "fma_gflops",
 * "threads", "read_curve": [[MB, GB/s], ...]). */
bench_limits_t bench_read_limits(const char *path);

/* Read bandwidth for a working set of `mb` (that may partly fit in the
 * caches): the best measured for the buffers at least that large (the
 * largest buffer's when none is).  A buffer streams no faster than a
 * smaller one, so each larger buffer's figure is one the working set can
 * reach too; the best of them, not the next size's alone, since any one
 * may have been measured while another tenant took bandwidth (a 676 MB
 * frame once read 32.3 GB/s against 30.8 measured for 1 GB and 32.0 for 2 GB). */
double bench_read_limit_at(const bench_limits_t *l, double mb);

/* Best-of-trials read bandwidth (GB/s) over `bytes` with `threads` threads
 * (limits.h); *median_out (may be NULL) receives the median of the trials. */
double bench_read_gbs(int threads, size_t bytes, int trials, double *median_out);

/* Measures the limits: the read bandwidth curve (buffers of 16 MB to 1 GB,
 * 2 GB in full; the limit is the best of the buffers of 1 GB and more) and
 * the FMA peak (best of 5). */
bench_limits_t bench_measure_limits(int threads, int full, double *read_median, double *fma_median);

/* The same in a child process, so the buffers do not count in this
 * process's peak memory (getrusage RUSAGE_SELF). */
bench_limits_t bench_measure_limits_forked(int threads, int full);

/* A limit measured right now, in a child process (its buffer does not count
 * in this process's peak memory): kind 'r' = read bandwidth (GB/s, best of
 * 5: with 3 a 19 MB probe had stayed 2% below what the interpolation read
 * just after) over `bytes` (clamped to 1 MB .. 1 GB), kind 'f' = FMA peak
 * (GFLOP/s, best of 5).  0 if it could not be measured.  Callers measure before and
 * after a kernel and take the better: another tenant can only lower it. */
double bench_limit_now(char kind, int threads, double bytes);

/* Figures above their limit: the limit was measured wrong (or the figure's
 * FLOP or byte count is), a defect of the benchmark, not a result. */
extern int bench_defects; /* figures above their limit so far */
/* A figure up to this much above its measured limit is at the limit
 * (fraction 1): the limit probes' own spread between runs here (best
 * against median of their trials: read bandwidth 3%, FMA peak 2%); more
 * is a bench defect.  Seen: a DRAM-bound frame at 100.2% and 101.5%. */
#define BENCH_LIMIT_NOISE 0.02

/* "NN%" of the limit, or a defect notice when the figure is above it. */
const char *bench_pct(double value, double limit);

/* "key": value / limit for the JSON; null (and a BENCH DEFECT line) when the
 * figure is above its limit, so no fraction in the JSON exceeds 1. */
void bench_json_fraction(FILE *js, const char *key, double value, double limit);

void bench_json_stats(FILE *js, const char *key, bstats s, double scale);

/* A JSON string value (escapes quotes and backslashes). */
void bench_json_str(FILE *js, const char *key, const char *value);

void bench_device(cd_context *ocl, char *dev, size_t size);

/* ------------------------------------------------------------------ */
/* Reading results (bench_report, bench_headline)                      */

struct cJSON;
/* The JSON file at path (cJSON_Delete it), or NULL with a message on stderr. */
struct cJSON *bench_json_read(const char *path);
/* The node at a dotted path ("bind.mpairs_s.median"), NULL if absent. */
const struct cJSON *bench_json_at(const struct cJSON *o, const char *path);
/* The number at a dotted path; NAN if absent. */
double bench_json_num(const struct cJSON *o, const char *path);
/* The string member key, "" if absent. */
const char *bench_json_text(const struct cJSON *o, const char *key);
/* 437645 -> "437,645"; "-" for NAN.  One of eight rotating buffers. */
const char *bench_grouped(double v);

#endif
