/* Minimal test framework: each tests/test_*.c defines register_<name>_tests(). */
#ifndef CD_TEST_H
#define CD_TEST_H
#include <math.h>
#include <stdio.h>

/* Values in a deformed cage of binding b (the length argument of cd_evaluate*
 * for arrays the tests size from the binding). */
#define CAGE_LEN(b) (3 * (size_t)cd_binding_cage_vertex_count(b))
/* the same for solver targets and mesh positions */
#define TARGETS_LEN(s) (3 * (size_t)cd_solver_handle_count(s))
#define MESH_LEN(m) (3 * (size_t)cd_mesh_vertex_count(m))

typedef void (*test_fn)(void);
void test_register(const char *name, test_fn fn);
void test_check(int ok, const char *file, int line, const char *expr);
void test_skip(const char *why);
/* Directory with real data (../shared/data) or NULL when absent. */
const char *test_shared_data(void);
/* A fresh temporary directory for this run (created on first call). */
const char *test_tmpdir(void);
/* The size of a file in bytes, -1 if it cannot be opened. */
long test_file_size(const char *path);

#define CHECK(cond) test_check(!!(cond), __FILE__, __LINE__, #cond)
#define CHECK_NEAR(a, b, tol)                                                                         \
    do {                                                                                              \
        double cd_a_ = (double)(a), cd_b_ = (double)(b), cd_t_ = (double)(tol);                       \
        int cd_ok_ = fabs(cd_a_ - cd_b_) <= cd_t_;                                                    \
        if (!cd_ok_)                                                                                  \
            fprintf(stderr, "    %s = %.17g, %s = %.17g, |diff| %.3g > %.3g\n", #a, cd_a_, #b, cd_b_, \
                    fabs(cd_a_ - cd_b_), cd_t_);                                                      \
        test_check(cd_ok_, __FILE__, __LINE__, #a " ~ " #b);                                          \
    } while (0)

/* One line per test file; main.c calls each. */
void register_obj_tests(void);
void register_solver_tests(void);
void register_mvc_tests(void);
void register_cage_tests(void);
void register_binding_tests(void);
void register_scene_tests(void);
void register_api_tests(void);
void register_robust_tests(void);
void register_autocage_tests(void);
void register_batch_tests(void);
void register_host_bind_tests(void);
void register_api_lengths_tests(void);
void register_stream_tests(void);
void register_handles_tests(void);
void register_timings_tests(void);
void register_outside_tests(void);
void register_direct_write_tests(void);
void register_bindfile_stream_tests(void);
void register_pool_tests(void);
void register_careful_pair_tests(void);
void register_near_plane_tests(void);
void register_large_alloc_tests(void);
void register_block_cache_tests(void);
void register_bindfile_load_tests(void);
#endif
