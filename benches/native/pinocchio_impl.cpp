// Pinocchio's side of the native benchmark (benches/bench_native.py).
//
// Compiled with the flags that the pin wheel's libpinocchio_default was built for (no -march:
// Eigen's alignment must match the library's), with PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION so
// that rnea, crba, ... come from the prebuilt library. Everything the rest of the harness sees is
// a plain C interface of double arrays (bench.h): the generated C of calcgraph and CasADi is
// compiled with other flags in other objects and never touches an Eigen object.
//
// The model is read from a small text file that bench_native.py writes from a pinocchio.Model
// (pin.buildModelFromUrdf for a URDF robot): one line per joint, in Pinocchio's order, as
// model_file.h reads it, and a line "gravity gx gy gz". An optional line "base_columns j1 j2 ..." lists the columns of the joint torque regressor that the
// base regressor keeps.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/regressor.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bench.h"
#include "model_file.h"

namespace {

pinocchio::Model g_model, g_model0;  // g_model0: the same model without gravity (for c alone)
pinocchio::Data *g_data = nullptr, *g_data0 = nullptr;
int g_n = 0;                         // nv
int g_nq = 0;
std::vector<int> g_columns;          // the base columns of the regressor (the model file's base_columns)
Eigen::VectorXd g_q, g_v, g_a;       // computeJointTorqueRegressor's arguments (the library's instantiation)

// The library instantiates the algorithms for Eigen::Ref<const VectorXd> arguments: passing exactly
// that type (a Ref to a Map of the caller's array, no copy) keeps the compiler from instantiating
// them again here, which takes a minute and differs from the library's code.
using Ref = Eigen::Ref<const Eigen::VectorXd>;
inline Ref Vec(const double *x, int n) { return Ref(Eigen::Map<const Eigen::VectorXd>(x, n)); }

void copy_out(const Eigen::VectorXd &v, double *out)
{
    std::memcpy(out, v.data(), sizeof(double) * (size_t)g_n);
}

// The model of `path` into `model` (gravity from the file, or zero), or -1 with a message.
int build(const char *path, pinocchio::Model &model, bool gravity, char *error, int size)
{
    std::ifstream in(path);
    if (!in) {
        std::snprintf(error, (size_t)size, "cannot read %s", path);
        return -1;
    }
    std::string line, word;
    Eigen::Vector3d g(0, 0, -9.81);
    int count = 0;
    while (std::getline(in, line)) {
        std::istringstream s(line);
        if (!(s >> word) || word[0] == '#')
            continue;
        if (word == "gravity") {
            s >> g[0] >> g[1] >> g[2];
            continue;
        }
        if (word == "base_columns") {
            g_columns.clear();
            for (int c; s >> c;)
                g_columns.push_back(c);
            continue;
        }
        if (!model_file::add_joint(model, std::stoi(word), s, count, path, line, error, size))
            return -1;
    }
    model.gravity.linear(gravity ? g : Eigen::Vector3d::Zero());
    const bool free_flyer = model.njoints > 1 && model.joints[1].shortname() == "JointModelFreeFlyer";
    if (model.nq != model.nv + (free_flyer ? 1 : 0)) {
        std::snprintf(error, (size_t)size, "%s: nq %d, nv %d", path, model.nq, model.nv);
        return -1;
    }
    return model.nv;
}

}  // namespace

// The library instantiates computeJointTorqueRegressor for VectorXd arguments (a weak symbol of
// libpinocchio_default): declared here, so that this file uses that code and does not instantiate
// the template again.
namespace pinocchio {
extern template DataTpl<double, 0, JointCollectionDefaultTpl>::MatrixXs &
computeJointTorqueRegressor<double, 0, JointCollectionDefaultTpl, Eigen::VectorXd, Eigen::VectorXd, Eigen::VectorXd>(
    const ModelTpl<double, 0, JointCollectionDefaultTpl> &, DataTpl<double, 0, JointCollectionDefaultTpl> &,
    const Eigen::MatrixBase<Eigen::VectorXd> &, const Eigen::MatrixBase<Eigen::VectorXd> &,
    const Eigen::MatrixBase<Eigen::VectorXd> &);
}

// Reads the model (once per process); its number of velocities, or -1 with a message in error.
extern "C" int pin_load(const char *path, char *error, int size)
{
    if (g_data != nullptr) {
        std::snprintf(error, (size_t)size, "pin_load: a model is loaded already");
        return -1;
    }
    if (build(path, g_model, true, error, size) < 0 || build(path, g_model0, false, error, size) < 0)
        return -1;
    g_data = new pinocchio::Data(g_model);  // never freed: one model per process
    g_data0 = new pinocchio::Data(g_model0);
    g_n = g_model.nv;
    g_nq = g_model.nq;
    g_q.resize(g_nq);
    g_v.resize(g_n);
    g_a.resize(g_n);
    return g_n;
}

extern "C" int pin_bodies(void)
{
    return (int)g_model.njoints - 1;
}

extern "C" int pin_nq(void)
{
    return g_nq;
}

extern "C" int pin_base_count(void)
{
    return (int)g_columns.size();
}

// The timed functions: Pinocchio's algorithm on the arrays (Eigen::Map, no copy in), its result
// copied out into the caller's array (row-major, both halves of a symmetric matrix).

extern "C" void pin_tau(const double *q, const double *qd, const double *qdd, double *out)
{
    copy_out(pinocchio::rnea(g_model, *g_data, Vec(q, g_nq), Vec(qd, g_n), Vec(qdd, g_n)), out);
}

extern "C" void pin_inertia(const double *q, const double *, const double *, double *out)
{
    // crba (LOCAL convention, the faster one) fills the upper triangle; both halves are copied out
    const Eigen::MatrixXd &M = pinocchio::crba(g_model, *g_data, Vec(q, g_nq));
    for (int k = 0; k < g_n; ++k)
        for (int i = 0; i <= k; ++i)
            out[i * g_n + k] = out[k * g_n + i] = M(i, k);
}

extern "C" void pin_gravity(const double *q, const double *, const double *, double *out)
{
    copy_out(pinocchio::computeGeneralizedGravity(g_model, *g_data, Vec(q, g_nq)), out);
}

extern "C" void pin_nle(const double *q, const double *qd, const double *, double *out)
{
    copy_out(pinocchio::nonLinearEffects(g_model, *g_data, Vec(q, g_nq), Vec(qd, g_n)), out);
}

extern "C" void pin_c(const double *q, const double *qd, const double *, double *out)
{
    // nonLinearEffects of the same model with zero gravity: c(q, qd) alone
    copy_out(pinocchio::nonLinearEffects(g_model0, *g_data0, Vec(q, g_nq), Vec(qd, g_n)), out);
}

extern "C" void pin_coriolis(const double *q, const double *qd, const double *, double *out)
{
    const Eigen::MatrixXd &C = pinocchio::computeCoriolisMatrix(g_model, *g_data, Vec(q, g_nq), Vec(qd, g_n));
    for (int i = 0; i < g_n; ++i)
        for (int k = 0; k < g_n; ++k)
            out[i * g_n + k] = C(i, k);
}

// aba's q'' for the joint forces tau, which the harness passes as its third array (qdd)
extern "C" void pin_aba(const double *q, const double *qd, const double *tau, double *out)
{
    copy_out(pinocchio::aba(g_model, *g_data, Vec(q, g_nq), Vec(qd, g_n), Vec(tau, g_n)), out);
}

extern "C" void pin_minverse(const double *q, const double *, const double *, double *out)
{
    // computeMinverse fills the upper triangle; both halves are copied out
    const auto &M = pinocchio::computeMinverse(g_model, *g_data, Vec(q, g_nq));
    for (int k = 0; k < g_n; ++k)
        for (int i = 0; i <= k; ++i)
            out[i * g_n + k] = out[k * g_n + i] = M(i, k);
}

// Not timed: the reference for NAME_model (H, the Christoffel symbols C^i_kl, hG), as
// tests/reference.py computes it: crba, rnea at rest, and rnea without gravity and acceleration
// polarised over pairs of unit velocities (exact, no finite differences).
extern "C" void pin_model_reference(const double *q, const double *, const double *, double *out)
{
    const int n = g_n;
    double *H = out, *C = out + n * n, *hG = out + n * n + n * n * n;
    pin_inertia(q, nullptr, nullptr, H);
    pin_gravity(q, nullptr, nullptr, hG);
    Eigen::VectorXd zero = Eigen::VectorXd::Zero(n), v(n), diag_k(n);
    std::vector<Eigen::VectorXd> diag(n);
    for (int k = 0; k < n; ++k) {
        v = zero;
        v[k] = 1.0;
        diag[k] = pinocchio::rnea(g_model0, *g_data0, Vec(q, g_nq), Ref(v), Ref(zero));
    }
    for (int k = 0; k < n; ++k)
        for (int l = 0; l <= k; ++l) {
            Eigen::VectorXd c;
            if (k == l) {
                c = diag[k];
            } else {
                v = zero;
                v[k] = v[l] = 1.0;
                c = 0.5 * (pinocchio::rnea(g_model0, *g_data0, Vec(q, g_nq), Ref(v), Ref(zero)) - diag[k] - diag[l]);
            }
            for (int i = 0; i < n; ++i)
                C[(i * n + k) * n + l] = C[(i * n + l) * n + k] = c[i];
        }
}

// computeJointTorqueRegressor (n x 10n; the arguments copied into VectorXd, the type the library
// instantiates), copied out row-major; the base regressor is the same with the base columns alone
// (Pinocchio has no base regressor of its own).
static const Eigen::MatrixXd &regressor(const double *q, const double *qd, const double *qdd)
{
    std::memcpy(g_q.data(), q, sizeof(double) * (size_t)g_nq);
    std::memcpy(g_v.data(), qd, sizeof(double) * (size_t)g_n);
    std::memcpy(g_a.data(), qdd, sizeof(double) * (size_t)g_n);
    return pinocchio::computeJointTorqueRegressor(g_model, *g_data, g_q, g_v, g_a);
}

extern "C" void pin_regressor(const double *q, const double *qd, const double *qdd, double *out)
{
    const Eigen::MatrixXd &Y = regressor(q, qd, qdd);
    const int p = (int)Y.cols();
    for (int i = 0; i < g_n; ++i)
        for (int j = 0; j < p; ++j)
            out[i * p + j] = Y(i, j);
}

extern "C" void pin_base_regressor(const double *q, const double *qd, const double *qdd, double *out)
{
    const Eigen::MatrixXd &Y = regressor(q, qd, qdd);
    const int b = (int)g_columns.size();
    for (int i = 0; i < g_n; ++i)
        for (int j = 0; j < b; ++j)
            out[i * b + j] = Y(i, g_columns[(size_t)j]);
}

// The analytical derivatives (Carpentier and Mansard, RSS 2018), each copied out row-major as
// bench.h lays them out: computeRNEADerivatives' dtau/dq then dtau/dv (n x n each);
// computeABADerivatives' dqdd/dq, dqdd/dv and Minv (its upper triangle, both halves copied out).
static void copy_matrix(const Eigen::MatrixXd &M, double *out)
{
    for (int i = 0; i < g_n; ++i)
        for (int k = 0; k < g_n; ++k)
            out[i * g_n + k] = M(i, k);
}

extern "C" void pin_rnea_derivatives(const double *q, const double *qd, const double *qdd, double *out)
{
    pinocchio::computeRNEADerivatives(g_model, *g_data, Vec(q, g_nq), Vec(qd, g_n), Vec(qdd, g_n));
    copy_matrix(g_data->dtau_dq, out);
    copy_matrix(g_data->dtau_dv, out + g_n * g_n);
}

extern "C" void pin_aba_derivatives(const double *q, const double *qd, const double *tau, double *out)
{
    pinocchio::computeABADerivatives(g_model, *g_data, Vec(q, g_nq), Vec(qd, g_n), Vec(tau, g_n));
    copy_matrix(g_data->ddq_dq, out);
    copy_matrix(g_data->ddq_dv, out + g_n * g_n);
    double *Minv = out + 2 * g_n * g_n;
    const Eigen::MatrixXd &M = g_data->Minv;
    for (int k = 0; k < g_n; ++k)
        for (int i = 0; i <= k; ++i)
            Minv[i * g_n + k] = Minv[k * g_n + i] = M(i, k);
}
