// The joint lines of the benches' Pinocchio model files, shared by pinocchio_impl.cpp (bench_native)
// and constrained_impl.cpp (bench_constrained):
//   parent TYPE ax ay az  R00 R01 R02 R10 ... R22  px py pz  m cx cy cz  I00 I01 ... I22
// TYPE is RX, RY, RZ, RU (revolute, unaligned axis), PX, PY, PZ, PU or FF (the free-flyer of a
// floating base, the first joint only; its axis ignored); R, p the joint placement in the parent
// joint's frame; m, c, I the body's mass, centre of mass and inertia about it.

#ifndef BENCH_MODEL_FILE_H
#define BENCH_MODEL_FILE_H

#include <pinocchio/multibody.hpp>

#include <cstdio>
#include <sstream>
#include <string>

namespace model_file {

// R (row by row) then p, read from s.
inline pinocchio::SE3 placement(std::istringstream &s)
{
    Eigen::Matrix3d R;
    Eigen::Vector3d p;
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k)
            s >> R(r, k);
    s >> p[0] >> p[1] >> p[2];
    return pinocchio::SE3(R, p);
}

// The rest of a joint line (its parent read already) added to `model` as joint ++count, with its
// body. False, with a message naming `path` and the line, where it is malformed or of an unknown
// type. Joints are added as the generic JointModel, whose addJoint the library instantiates.
inline bool add_joint(pinocchio::Model &model, int parent, std::istringstream &s, int &count,
                      const char *path, const std::string &line, char *error, int size)
{
    std::string type;
    Eigen::Vector3d axis, c;
    Eigen::Matrix3d I;
    double m;
    s >> type >> axis[0] >> axis[1] >> axis[2];
    const pinocchio::SE3 M = placement(s);
    s >> m >> c[0] >> c[1] >> c[2];
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k)
            s >> I(r, k);
    if (!s || parent < 0 || parent > count) {
        std::snprintf(error, (size_t)size, "%s: malformed line: %s", path, line.c_str());
        return false;
    }
    pinocchio::JointModel jm;
    if (type == "RX") jm = pinocchio::JointModelRX();
    else if (type == "RY") jm = pinocchio::JointModelRY();
    else if (type == "RZ") jm = pinocchio::JointModelRZ();
    else if (type == "RU") jm = pinocchio::JointModelRevoluteUnaligned(axis);
    else if (type == "PX") jm = pinocchio::JointModelPX();
    else if (type == "PY") jm = pinocchio::JointModelPY();
    else if (type == "PZ") jm = pinocchio::JointModelPZ();
    else if (type == "PU") jm = pinocchio::JointModelPrismaticUnaligned(axis);
    else if (type == "FF" && count == 0) jm = pinocchio::JointModelFreeFlyer();
    else {
        std::snprintf(error, (size_t)size, "%s: unknown joint type %s", path, type.c_str());
        return false;
    }
    const pinocchio::JointIndex j = model.addJoint((pinocchio::JointIndex)parent, jm, M, "j" + std::to_string(++count));
    model.appendBodyToJoint(j, pinocchio::Inertia(m, c, I), pinocchio::SE3::Identity());
    return true;
}

}  // namespace model_file

#endif
