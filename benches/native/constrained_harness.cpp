// The constrained-dynamics benchmark's driver (benches/bench_constrained.py writes its inputs).
//
//   constrained_harness MODEL.txt STATES.bin SAMPLES BATCH_US TOL LABEL=LIB.so [LABEL=LIB.so ...]
//
// MODEL.txt is Pinocchio's model and constraints (constrained_impl.cpp); STATES.bin holds the
// states (int32 count, nq, nv; then per state q[nq], qd[nv], tau[nv] as doubles), velocities
// that keep the constraints; each LIB.so lists its implementations as bench.h's bench_impls
// (f(q, qd, tau, out): out = q'' then Sigma). As harness.cpp: every implementation is checked
// against constraintDynamics on every state (largest difference relative to max(1, max |ref|) at
// most TOL, or it is not timed), then all are timed interleaved, round robin, SAMPLES rounds of
// about BATCH_US of thread CPU time each, cycling through the states; minimum and median ns per
// call. Output: one JSON object on stdout.

#include <dlfcn.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "bench.h"

extern "C" int pinc_load(const char *path, char *error, int size);
extern "C" int pinc_nq(void);
extern "C" int pinc_reactions(void);
extern "C" void pinc_constrained(const double *q, const double *qd, const double *tau, double *out);

namespace {

struct Entry {
    std::string impl, via, flags;
    bench_fn fn;
    std::vector<double> out;
    double error = 0.0;
    bool ok = true;
    long batch = 0;
    std::vector<double> ns;
};

double cpu_ns()
{
    timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

volatile double sink;

}  // namespace

int main(int argc, char **argv)
{
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s MODEL STATES SAMPLES BATCH_US TOL LABEL=LIB ...\n", argv[0]);
        return 2;
    }
    char error[512];
    const int nv = pinc_load(argv[1], error, sizeof error);
    if (nv < 0) {
        std::fprintf(stderr, "%s\n", error);
        return 1;
    }
    const int nq = pinc_nq(), r = pinc_reactions(), m = nv + r;
    FILE *f = std::fopen(argv[2], "rb");
    int32_t head[3];
    if (f == nullptr || std::fread(head, sizeof head, 1, f) != 1 || head[1] != nq || head[2] != nv) {
        std::fprintf(stderr, "%s: not the states of this model\n", argv[2]);
        return 1;
    }
    const int count = head[0], width = nq + 2 * nv;
    std::vector<double> states((size_t)count * width);
    if (std::fread(states.data(), sizeof(double), states.size(), f) != states.size()) {
        std::fprintf(stderr, "%s: short file\n", argv[2]);
        return 1;
    }
    std::fclose(f);
    const int samples = std::atoi(argv[3]);
    const double batch_ns = std::atof(argv[4]) * 1e3, tol = std::atof(argv[5]);

    std::vector<Entry> entries;
    entries.push_back({"pinocchio", "constraintDynamics", "", pinc_constrained});
    for (int a = 6; a < argc; ++a) {
        const char *eq = std::strchr(argv[a], '=');
        const std::string label(argv[a], eq ? (size_t)(eq - argv[a]) : 0);
        void *lib = dlopen(eq ? eq + 1 : argv[a], RTLD_NOW | RTLD_LOCAL);
        if (lib == nullptr) {
            std::fprintf(stderr, "%s\n", dlerror());
            return 1;
        }
        auto list = (bench_list_fn)dlsym(lib, "bench_impls");
        int k = 0;
        const bench_impl *impls = list(&k);
        for (int i = 0; i < k; ++i)
            entries.push_back({impls[i].impl, impls[i].via, label, impls[i].fn});
    }
    for (Entry &e : entries)
        e.out.assign((size_t)m + 1, 0.0);

    auto at = [&](int t, int part) { return &states[(size_t)t * width + (part == 0 ? 0 : part == 1 ? nq : nq + nv)]; };
    std::vector<double> ref((size_t)m);
    for (Entry &e : entries) {  // 1. verification against constraintDynamics
        for (int t = 0; t < count; ++t) {
            pinc_constrained(at(t, 0), at(t, 1), at(t, 2), ref.data());
            e.fn(at(t, 0), at(t, 1), at(t, 2), e.out.data());
            double scale = 1.0, diff = 0.0;
            for (int k = 0; k < m; ++k) {
                scale = std::max(scale, std::fabs(ref[(size_t)k]));
                const double d = std::fabs(e.out[(size_t)k] - ref[(size_t)k]);
                diff = std::isnan(d) ? INFINITY : std::max(diff, d);
            }
            e.error = std::max(e.error, diff / scale);
        }
        e.ok = e.error <= tol;
    }
    std::vector<Entry *> timed;
    for (Entry &e : entries)
        if (e.ok)
            timed.push_back(&e);
    auto run = [&](Entry &e, long calls, long offset) {
        double *out = e.out.data(), acc = 0.0;
        const double t0 = cpu_ns();
        for (long it = 0; it < calls; ++it) {
            const int t = (int)((it + offset) % count);
            e.fn(at(t, 0), at(t, 1), at(t, 2), out);
            acc += out[0] + out[m - 1];
        }
        const double dt = cpu_ns() - t0;
        sink = sink + acc;
        return dt;
    };
    for (Entry *e : timed) {  // 2. timing: calibrate a batch, then interleaved rounds
        long calls = 16;
        double t = run(*e, calls, 0);
        while (t < 0.2 * batch_ns && calls < (1L << 30)) {
            calls *= 2;
            t = run(*e, calls, 0);
        }
        e->batch = std::max(16L, (long)(batch_ns / (t / (double)calls)));
    }
    const size_t E = timed.size();
    for (int s = 0; s < samples; ++s)
        for (size_t k = 0; k < E; ++k) {
            const size_t j = (s % 2 == 0) ? (k + (size_t)s) % E : (E - 1 - k + (size_t)s) % E;
            timed[j]->ns.push_back(run(*timed[j], timed[j]->batch, 37L * s) / (double)timed[j]->batch);
        }
    std::printf("{\"nv\": %d, \"reactions\": %d, \"states\": %d, \"samples\": %d, \"tol\": %g, \"entries\": [\n",
                nv, r, count, samples, tol);
    for (size_t k = 0; k < entries.size(); ++k) {
        const Entry &e = entries[k];
        std::printf("  {\"impl\": \"%s\", \"via\": \"%s\", \"flags\": \"%s\", \"error\": %.3g, \"ok\": %s",
                    e.impl.c_str(), e.via.c_str(), e.flags.c_str(), std::isfinite(e.error) ? e.error : 1e300,
                    e.ok ? "true" : "false");
        if (!e.ns.empty())
            std::printf(", \"min_ns\": %.4g, \"median_ns\": %.4g", *std::min_element(e.ns.begin(), e.ns.end()),
                        median(e.ns));
        std::printf("}%s\n", k + 1 < entries.size() ? "," : "");
    }
    std::printf("]}\n");
    return 0;
}
