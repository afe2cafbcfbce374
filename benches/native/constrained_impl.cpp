// Pinocchio's side of the constrained-dynamics benchmark (benches/bench_constrained.py):
// constraintDynamics (q'' and the contact forces of rigid 3D constraints) on a model and its
// constraints read from a text file, behind a plain C interface of double arrays.
//
// Compiled as pinocchio_impl.cpp is (the wheel's SSE2 library, PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION):
// constraintDynamics and initConstraintDynamics come from libpinocchio_default, which instantiates
// them for VectorXd arguments, so the arrays are copied into VectorXd (as the regressor's are).
//
// The file, one item per line:
//   gravity gx gy gz
//   parent TYPE ax ay az  R00 ... R22  px py pz  m cx cy cz  I00 ... I22     (a joint, as model_file.h reads it)
//   contact3d j1 R00 ... R22 px py pz  j2 R00 ... R22 px py pz               (CONTACT_3D, LOCAL_WORLD_ALIGNED)

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "model_file.h"

namespace {

using Models = std::vector<pinocchio::RigidConstraintModel>;  // the allocator the library instantiates
using Datas = std::vector<pinocchio::RigidConstraintData>;

pinocchio::Model g_model;
pinocchio::Data *g_data = nullptr;
Models g_constraints;
Datas *g_datas = nullptr;
Eigen::VectorXd g_q, g_v, g_tau;

}  // namespace

extern "C" int pinc_load(const char *path, char *error, int size)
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
        if (word == "contact3d") {
            int j1, j2;
            s >> j1;
            const pinocchio::SE3 p1 = model_file::placement(s);
            s >> j2;
            const pinocchio::SE3 p2 = model_file::placement(s);
            if (!s) {
                std::snprintf(error, (size_t)size, "%s: malformed line: %s", path, line.c_str());
                return -1;
            }
            g_constraints.emplace_back(pinocchio::CONTACT_3D, g_model, (pinocchio::JointIndex)j1, p1,
                                       (pinocchio::JointIndex)j2, p2, pinocchio::LOCAL_WORLD_ALIGNED);
            continue;
        }
        if (!model_file::add_joint(g_model, std::stoi(word), s, count, path, line, error, size))
            return -1;
    }
    g_model.gravity.linear(g);
    g_data = new pinocchio::Data(g_model);  // never freed: one model per process
    g_datas = new Datas();
    for (const auto &cm : g_constraints)
        g_datas->push_back(pinocchio::RigidConstraintData(cm));
    pinocchio::initConstraintDynamics(g_model, *g_data, g_constraints, *g_datas);
    g_q.resize(g_model.nq);
    g_v.resize(g_model.nv);
    g_tau.resize(g_model.nv);
    return g_model.nv;
}

extern "C" int pinc_nq(void) { return g_model.nq; }
extern "C" int pinc_reactions(void) { return 3 * (int)g_constraints.size(); }

// q'' (nv) and the constraints' forces (3 each: the force on joint 1's frame, world axes) into out
extern "C" void pinc_constrained(const double *q, const double *qd, const double *tau, double *out)
{
    std::memcpy(g_q.data(), q, sizeof(double) * (size_t)g_model.nq);
    std::memcpy(g_v.data(), qd, sizeof(double) * (size_t)g_model.nv);
    std::memcpy(g_tau.data(), tau, sizeof(double) * (size_t)g_model.nv);
    const Eigen::VectorXd &a = pinocchio::constraintDynamics(g_model, *g_data, g_q, g_v, g_tau, g_constraints, *g_datas);
    std::memcpy(out, a.data(), sizeof(double) * (size_t)g_model.nv);
    for (size_t k = 0; k < g_datas->size(); ++k)
        std::memcpy(out + g_model.nv + 3 * k, (*g_datas)[k].contact_force.linear().data(), 3 * sizeof(double));
}
