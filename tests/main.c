/* Test runner: runs every registered test (or those whose name contains
 * argv[1]) and ends with the line "N passed, N failed[, N skipped]". */
#include "test.h"
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define MAX_TESTS 512
static struct {
    const char *name;
    test_fn fn;
} tests[MAX_TESTS];
static int test_count;
static int current_failed, current_skipped, current_checks;
static char tmpdir[256];

void test_register(const char *name, test_fn fn)
{
    if (test_count < MAX_TESTS) {
        tests[test_count].name = name;
        tests[test_count].fn = fn;
        test_count++;
    }
}

void test_check(int ok, const char *file, int line, const char *expr)
{
    current_checks++;
    if (!ok) {
        if (current_failed < 10) fprintf(stderr, "    FAILED %s:%d: %s\n", file, line, expr);
        current_failed++;
    }
}

void test_skip(const char *why)
{
    current_skipped = 1;
    fprintf(stderr, "    skipped: %s\n", why);
}

const char *test_shared_data(void)
{
    static const char *candidates[] = {"../shared/data", "../../shared/data", NULL};
    const char *env = getenv("CAGEDEFORM_SHARED_DATA");
    if (env && access(env, R_OK) == 0) return env;
    for (int i = 0; candidates[i]; i++)
        if (access(candidates[i], R_OK) == 0) return candidates[i];
    return NULL;
}

long test_file_size(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fclose(f);
    return n;
}

const char *test_tmpdir(void)
{
    if (!tmpdir[0]) {
        const char *base = getenv("TMPDIR");
        snprintf(tmpdir, sizeof tmpdir, "%s/cagedeform-test-XXXXXX", base ? base : "/tmp");
        if (!mkdtemp(tmpdir)) {
            perror("mkdtemp");
            exit(2);
        }
    }
    return tmpdir;
}

int main(int argc, char **argv)
{
    register_cage_tests();
    register_mvc_tests();
    register_binding_tests();
    register_obj_tests();
    register_solver_tests();
    register_scene_tests();
    register_api_tests();
    register_robust_tests();
    register_autocage_tests();
    register_batch_tests();
    register_host_bind_tests();
    register_api_lengths_tests();
    register_stream_tests();
    register_handles_tests();
    register_timings_tests();
    register_outside_tests();
    register_direct_write_tests();
    register_bindfile_stream_tests();
    register_pool_tests();
    register_careful_pair_tests();
    register_near_plane_tests();
    register_large_alloc_tests();
    register_block_cache_tests();
    register_bindfile_load_tests();
    int passed = 0, failed = 0, skipped = 0;
    for (int i = 0; i < test_count; i++) {
        if (argc > 1 && !strstr(tests[i].name, argv[1])) continue;
        current_failed = current_skipped = current_checks = 0;
        fprintf(stderr, "%s\n", tests[i].name);
        tests[i].fn();
        if (current_failed) {
            failed++;
            fprintf(stderr, "  FAIL %s (%d of %d checks failed)\n", tests[i].name, current_failed, current_checks);
        } else if (current_skipped && current_checks == 0) {
            skipped++;
        } else if (current_checks == 0) {
            failed++;
            fprintf(stderr, "  FAIL %s: made no checks\n", tests[i].name);
        } else {
            passed++;
        }
    }
    if (tmpdir[0]) {
        char cmd[300];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
        if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", tmpdir);
    }
    printf("%d passed, %d failed, %d skipped\n", passed, failed, skipped);
    return failed ? 1 : 0;
}
