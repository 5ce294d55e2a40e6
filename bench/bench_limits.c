/* The machine and its limits, measured in the run that measures the
 * kernels: memory read bandwidth (a STREAM-like sum over buffers of 16 MB to
 * 1-2 GB; the limit is the largest buffer's) and the single-precision FMA
 * peak (a register-resident FMA loop), with the thread count PoCL uses
 * (POCL_MAX_PTHREAD_COUNT, else every core).  Prints the machine, the PoCL
 * platform and device.  usage: bench_limits [quick|full] [JSON] */
#include "bench_common.h"
#include <CL/cl.h>
#include <sys/utsname.h>

static void cpu_model(char *buf, size_t size)
{
    snprintf(buf, size, "unknown CPU");
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (!f) return;
    char line[4096], name[256] = "unknown CPU";
    int family = -1, model = -1, stepping = -1, avx512 = 0, vm = 0;
    while (fgets(line, sizeof line, f)) {
        char *p = strchr(line, ':');
        if (!p) continue;
        p += 1 + strspn(p + 1, " \t");
        p[strcspn(p, "\n")] = 0;
        if (!strncmp(line, "model name", 10) && !strcmp(name, "unknown CPU")) snprintf(name, sizeof name, "%s", p);
        else if (!strncmp(line, "cpu family", 10) && family < 0) family = atoi(p);
        else if (!strncmp(line, "model\t", 6) && model < 0) model = atoi(p);
        else if (!strncmp(line, "stepping", 8) && stepping < 0) stepping = atoi(p);
        else if (!strncmp(line, "flags", 5)) {
            avx512 = strstr(p, "avx512f") != NULL;
            vm = strstr(p, "hypervisor") != NULL;
            break;
        }
    }
    fclose(f);
    snprintf(buf, size, "%s (family %d model %d stepping %d%s%s)", name, family, model, stepping,
             avx512 ? ", AVX-512" : "", vm ? ", virtual machine" : "");
}

/* PoCL (first platform with a CPU device, else the first): platform name and
 * version, device, compute units. */
static void opencl_info(char *platform, size_t psize, char *device, size_t dsize, cl_uint *units)
{
    snprintf(platform, psize, "none");
    snprintf(device, dsize, "none");
    *units = 0;
    cl_platform_id ids[16];
    cl_uint n = 0;
    if (clGetPlatformIDs(16, ids, &n) != CL_SUCCESS || n == 0) return;
    for (cl_uint i = 0; i < n; i++) {
        cl_device_id d;
        cl_uint nd = 0;
        if (clGetDeviceIDs(ids[i], CL_DEVICE_TYPE_CPU, 1, &d, &nd) != CL_SUCCESS || nd == 0) {
            if (i + 1 < n) continue;
            if (clGetDeviceIDs(ids[i], CL_DEVICE_TYPE_ALL, 1, &d, &nd) != CL_SUCCESS || nd == 0) return;
        }
        char name[256] = "", version[256] = "";
        clGetPlatformInfo(ids[i], CL_PLATFORM_NAME, sizeof name, name, NULL);
        clGetPlatformInfo(ids[i], CL_PLATFORM_VERSION, sizeof version, version, NULL);
        snprintf(platform, psize, "%s, %s", name, version);
        clGetDeviceInfo(d, CL_DEVICE_NAME, dsize, device, NULL);
        clGetDeviceInfo(d, CL_DEVICE_MAX_COMPUTE_UNITS, sizeof *units, units, NULL);
        return;
    }
}

int main(int argc, char **argv)
{
    int full = argc > 1 && !strcmp(argv[1], "full");
    const char *json = argc > 2 ? argv[2] : NULL;
    int threads = bench_threads();
    char cpu[256], platform[600], device[300], os[400];
    cl_uint units;
    cpu_model(cpu, sizeof cpu);
    opencl_info(platform, sizeof platform, device, sizeof device, &units);
    struct utsname u;
    if (uname(&u) == 0) snprintf(os, sizeof os, "%s %s %s", u.sysname, u.release, u.machine);
    else snprintf(os, sizeof os, "?");
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    double mem_gb = (double)sysconf(_SC_PHYS_PAGES) * (double)sysconf(_SC_PAGESIZE) / 1e9;
    printf("machine: %s, %ld cores online, %.1f GB memory, %s\n", cpu, cores, mem_gb, os);
    printf("OpenCL: %s; device %s, %u compute units\n", platform, device, units);
    printf("compiler: gcc %s\n", __VERSION__);
    printf("probes: %s\n", bench_isa_name());
    double read_med = 0, fma_med = 0;
    bench_limits_t l = bench_measure_limits(threads, full, &read_med, &fma_med);
    printf("limits with %d thread%s: read bandwidth", threads, threads > 1 ? "s" : "");
    for (int i = 0; i < l.curve_n; i++)
        printf(" %.0f MB: %.1f GB/s%s", l.curve_mb[i], l.curve_gbs[i], i + 1 < l.curve_n ? "," : "");
    printf(" (limit %.1f GB/s, median of trials %.1f); fp32 FMA peak %.0f GFLOP/s (median %.0f)\n", l.read_gbs,
           read_med, l.fma_gflops, fma_med);
    if (json) {
        FILE *js = fopen(json, "w");
        if (!js) {
            perror(json);
            return 4;
        }
        fprintf(js, "{");
        bench_json_str(js, "cpu", cpu);
        fprintf(js, ", ");
        bench_json_str(js, "os", os);
        fprintf(js, ", ");
        bench_json_str(js, "opencl_platform", platform);
        fprintf(js, ", ");
        bench_json_str(js, "opencl_device", device);
        fprintf(js, ", ");
        bench_json_str(js, "compiler", "gcc " __VERSION__);
        fprintf(js, ", ");
        bench_json_str(js, "isa", bench_isa_name());
        fprintf(js,
                ", \"cores\": %ld, \"memory_gb\": %.2f, \"compute_units\": %u, \"threads\": %d, \"mode\": \"%s\",\n",
                cores, mem_gb, units, threads, full ? "full" : "quick");
        fprintf(js, " \"read_curve\": [");
        for (int i = 0; i < l.curve_n; i++) fprintf(js, "%s[%.0f, %.3f]", i ? ", " : "", l.curve_mb[i], l.curve_gbs[i]);
        fprintf(
            js,
            "],\n \"read_gbs\": %.3f, \"read_gbs_median\": %.3f, \"fma_gflops\": %.2f, \"fma_gflops_median\": %.2f, "
            "\"wrong_results\": 0}\n",
            l.read_gbs, read_med, l.fma_gflops, fma_med);
        fclose(js);
    }
    return 0;
}
