// The native benchmark's driver (benches/bench_native.py writes its inputs and reads its output).
//
//   harness MODEL.txt SAMPLES BATCH_US TOL LABEL=LIB.so [LABEL=LIB.so ...]
//
// MODEL.txt is Pinocchio's model (pinocchio_impl.cpp); each LIB.so holds calcgraph's and CasADi's
// generated C for the same robot, compiled with one set of flags (LABEL), behind the plain C
// interface of bench.h. Everything runs in this one process:
//
// 1. verification: every implementation of every quantity against Pinocchio at VERIFY_STATES random
//    states (q, qd, qdd; forward dynamics reads qdd as the joint forces tau); the largest difference relative to max(1, max |reference|) must be at most
//    TOL, or the implementation is not timed (and the output says so);
// 2. timing, interleaved: SAMPLES rounds, each round one batch of calls of every implementation, in
//    an order that rotates from round to round; a batch takes about BATCH_US of CPU time, cycles
//    through a table of STATES precomputed states (so q, qd, qdd change on every call), and adds
//    two entries of every output to a sum that ends in a volatile sink (so no output is dead).
//    The time of a batch is the thread's CPU time over the batch, divided by its calls; each
//    implementation reports the minimum and the median over the rounds. The "empty" entries are
//    the same loop around a function that does nothing: nothing is subtracted from the others.
//
// Output: one JSON object on stdout.

#include <dlfcn.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bench.h"

namespace {

const int STATES = 128;         // the table the timed loops cycle through (a power of 2)
const int VERIFY_STATES = 64;   // states of the verification (other ones than the table's)

struct Entry {
    Entry(std::string quantity_, std::string impl_, std::string via_, std::string flags_, bench_fn fn_, bench_fn ref_)
        : quantity(quantity_), impl(impl_), via(via_), flags(flags_), fn(fn_), reference(ref_) {}
    std::string quantity, impl, via, flags;
    bench_fn fn;
    bench_fn reference;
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

uint64_t splitmix(uint64_t &s)
{
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

double uniform(uint64_t &s, double lo, double hi)
{
    return lo + (hi - lo) * (double)(splitmix(s) >> 11) * 0x1.0p-53;
}

// `count` states: q of length nq (a free-flyer's q[3..6] a random unit quaternion when nq > n),
// qd and qdd of length n.
void states(int nq, int n, int count, uint64_t seed, std::vector<double> &q, std::vector<double> &qd,
            std::vector<double> &qdd)
{
    q.resize((size_t)count * nq);
    qd.resize((size_t)count * n);
    qdd.resize(qd.size());
    for (size_t k = 0; k < q.size(); ++k)
        q[k] = uniform(seed, -M_PI, M_PI);
    for (size_t k = 0; k < qd.size(); ++k) {
        qd[k] = uniform(seed, -2.0, 2.0);
        qdd[k] = uniform(seed, -5.0, 5.0);
    }
    if (nq > n)
        for (int t = 0; t < count; ++t) {
            double *x = &q[(size_t)t * nq + 3], norm = 0.0;
            for (int k = 0; k < 4; ++k)
                norm += x[k] * x[k];
            for (int k = 0; k < 4; ++k)
                x[k] /= std::sqrt(norm);
        }
}

size_t out_size(const std::string &quantity, int n)
{
    if (quantity == "H" || quantity == "Cmat" || quantity == "Minv")
        return (size_t)n * n;
    if (quantity == "model")
        return (size_t)n * n + (size_t)n * n * n + n;
    if (quantity == "Y")
        return (size_t)n * 10 * pin_bodies();
    if (quantity == "Yb")
        return (size_t)n * pin_base_count();
    return (size_t)n;
}

bench_fn reference_of(const std::string &quantity)
{
    if (quantity == "tau") return pin_tau;
    if (quantity == "H") return pin_inertia;
    if (quantity == "hG") return pin_gravity;
    if (quantity == "nle") return pin_nle;
    if (quantity == "c") return pin_c;
    if (quantity == "Cmat") return pin_coriolis;
    if (quantity == "model") return pin_model_reference;
    if (quantity == "Y") return pin_regressor;
    if (quantity == "Yb") return pin_base_regressor;
    if (quantity == "fd") return pin_aba;
    if (quantity == "Minv") return pin_minverse;
    return nullptr;
}

void json_string(const std::string &s)
{
    std::putchar('"');
    for (char ch : s) {
        if (ch == '"' || ch == '\\') std::putchar('\\');
        std::putchar(ch);
    }
    std::putchar('"');
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

volatile double sink;

}  // namespace

int main(int argc, char **argv)
{
    if (argc < 6) {
        std::fprintf(stderr, "usage: %s MODEL.txt SAMPLES BATCH_US TOL LABEL=LIB.so ...\n", argv[0]);
        return 2;
    }
    char error[512];
    const int n = pin_load(argv[1], error, sizeof error);
    if (n < 0) {
        std::fprintf(stderr, "harness: %s\n", error);
        return 2;
    }
    const int nq = pin_nq();
    const int samples = std::atoi(argv[2]);
    const double batch_ns = std::atof(argv[3]) * 1e3;
    const double tol = std::atof(argv[4]);

    std::vector<Entry> entries;
    const struct { const char *quantity, *via; bench_fn fn; } pin[] = {
        {"tau", "rnea", pin_tau}, {"H", "crba", pin_inertia}, {"hG", "computeGeneralizedGravity", pin_gravity},
        {"nle", "nonLinearEffects", pin_nle}, {"c", "nonLinearEffects (gravity 0)", pin_c},
        {"Cmat", "computeCoriolisMatrix", pin_coriolis}, {"fd", "aba", pin_aba},
        {"Minv", "computeMinverse", pin_minverse}};
    for (const auto &p : pin)
        entries.emplace_back(p.quantity, "pinocchio", p.via, "wheel", p.fn, p.fn);
    if (pin_base_count() > 0) {  // the regressors, when the model file lists the base columns
        entries.emplace_back("Y", "pinocchio", "computeJointTorqueRegressor", "wheel", pin_regressor, pin_regressor);
        entries.emplace_back("Yb", "pinocchio", "computeJointTorqueRegressor, base columns", "wheel",
                             pin_base_regressor, pin_base_regressor);
    }
    for (int a = 5; a < argc; ++a) {
        const char *eq = std::strchr(argv[a], '=');
        if (eq == nullptr) {
            std::fprintf(stderr, "harness: expected LABEL=LIB.so, got %s\n", argv[a]);
            return 2;
        }
        const std::string label(argv[a], (size_t)(eq - argv[a])), path(eq + 1);
        void *lib = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
        bench_list_fn list = lib ? (bench_list_fn)dlsym(lib, "bench_impls") : nullptr;
        if (list == nullptr) {
            std::fprintf(stderr, "harness: %s: %s\n", path.c_str(), dlerror());
            return 2;
        }
        int count = 0;
        const bench_impl *impls = list(&count);
        for (int k = 0; k < count; ++k)
            entries.emplace_back(impls[k].quantity, impls[k].impl, impls[k].via, label, impls[k].fn,
                                 reference_of(impls[k].quantity));
    }
    for (Entry &e : entries)
        e.out.assign(out_size(e.quantity, n) + 1, 0.0);

    // 1. verification
    std::vector<double> vq, vqd, vqdd;
    states(nq, n, VERIFY_STATES, 12345, vq, vqd, vqdd);
    size_t largest = 0;
    for (const Entry &e : entries)
        largest = std::max(largest, out_size(e.quantity, n));
    std::vector<double> ref(largest + 1);
    for (Entry &e : entries) {
        if (e.reference == nullptr)
            continue;
        const size_t m = out_size(e.quantity, n);
        for (int t = 0; t < VERIFY_STATES; ++t) {
            const double *q = &vq[(size_t)t * nq], *qd = &vqd[(size_t)t * n], *qdd = &vqdd[(size_t)t * n];
            e.reference(q, qd, qdd, ref.data());
            e.fn(q, qd, qdd, e.out.data());
            double scale = 1.0, diff = 0.0;
            for (size_t k = 0; k < m; ++k) {
                scale = std::max(scale, std::fabs(ref[k]));
                const double d = std::fabs(e.out[k] - ref[k]);
                diff = std::isnan(d) ? INFINITY : std::max(diff, d);
            }
            e.error = std::max(e.error, diff / scale);
        }
        e.ok = e.error <= tol;
    }

    // 2. timing
    std::vector<double> q, qd, qdd;
    states(nq, n, STATES, 777, q, qd, qdd);
    std::vector<Entry *> timed;
    for (Entry &e : entries)
        if (e.ok)
            timed.push_back(&e);
    auto run = [&](Entry &e, long calls, long offset) {
        const size_t last = out_size(e.quantity, n) - 1;
        double *out = e.out.data(), acc = 0.0;
        const double t0 = cpu_ns();
        for (long it = 0; it < calls; ++it) {
            const size_t t = (size_t)((it + offset) & (STATES - 1));
            e.fn(&q[t * nq], &qd[t * n], &qdd[t * n], out);
            acc += out[0] + out[last];
        }
        const double t = cpu_ns() - t0;
        sink = sink + acc;
        return t;
    };
    for (Entry *e : timed) {  // calibrate: calls per batch for about batch_ns of CPU time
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
            Entry &e = *timed[j];
            e.ns.push_back(run(e, e.batch, 37L * s) / (double)e.batch);
        }

    std::printf("{\"n\": %d, \"samples\": %d, \"states\": %d, \"verify_states\": %d, \"tol\": %g, \"entries\": [\n",
                n, samples, STATES, VERIFY_STATES, tol);
    for (size_t k = 0; k < entries.size(); ++k) {
        const Entry &e = entries[k];
        std::printf("  {\"quantity\": ");
        json_string(e.quantity);
        std::printf(", \"impl\": ");
        json_string(e.impl);
        std::printf(", \"via\": ");
        json_string(e.via);
        std::printf(", \"flags\": ");
        json_string(e.flags);
        std::printf(", \"verified\": %s, \"error\": %.3g, \"ok\": %s", e.reference ? "true" : "false",
                    std::isfinite(e.error) ? e.error : 1e300, e.ok ? "true" : "false");
        if (!e.ns.empty())
            std::printf(", \"calls_per_batch\": %ld, \"min_ns\": %.4g, \"median_ns\": %.4g", e.batch,
                        *std::min_element(e.ns.begin(), e.ns.end()), median(e.ns));
        std::printf("}%s\n", k + 1 < entries.size() ? "," : "");
    }
    std::printf("]}\n");
    return 0;
}
