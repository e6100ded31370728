// pin_bench MODEL_FILE CALLS: times Pinocchio's CRBA, nonlinear effects and frame Jacobians
// on the planar tree written by mic_sffr/bench/pin_baseline.py (model_text()), and prints
// {"samples_ns": {"crba": [...], "nle": [...], "jacobians": [...], "all": [...]}, "crba": M}
// as JSON. One sample per call, steady_clock, after a warm-up of 1000 calls.
// pin_bench MODEL_FILE CALLS --count-only crba|nle|jacobians|all: CALLS calls of one part with no
// clock read and no output but one line {"part", "calls"}, for instruction counts under callgrind
// (mic_sffr/bench/instructions.py: the difference of two CALLS values, so start-up cancels).
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace pin = pinocchio;

int main(int argc, char** argv) {
  const bool count_only = argc == 5 && std::string(argv[3]) == "--count-only";
  if (argc != 3 && !count_only) {
    std::fprintf(stderr, "usage: pin_bench MODEL_FILE CALLS [--count-only crba|nle|jacobians|all]\n");
    return 2;
  }
  std::ifstream in(argv[1]);
  if (!in) {
    std::fprintf(stderr, "pin_bench: cannot open %s\n", argv[1]);
    return 2;
  }
  const long calls = std::atol(argv[2]);
  pin::Model model;
  std::vector<pin::JointIndex> ids;
  std::vector<pin::FrameIndex> tips;
  std::vector<double> q0;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    if (tag == "J") {
      std::string name, type;
      int parent;
      double px, py, m, cx, cy, izz;
      if (!(s >> name >> parent >> type >> px >> py >> m >> cx >> cy >> izz)) {
        std::fprintf(stderr, "pin_bench: %s:%d: bad joint line\n", argv[1], lineno);
        return 2;
      }
      const pin::SE3 place(Eigen::Matrix3d::Identity(), Eigen::Vector3d(px, py, 0));
      const pin::JointIndex par = parent < 0 ? 0 : ids.at(static_cast<size_t>(parent));
      pin::JointIndex id;
      if (type == "PX") id = model.addJoint(par, pin::JointModelPX(), place, name);
      else if (type == "PY") id = model.addJoint(par, pin::JointModelPY(), place, name);
      else if (type == "RZ") id = model.addJoint(par, pin::JointModelRZ(), place, name);
      else {
        std::fprintf(stderr, "pin_bench: %s:%d: joint type %s\n", argv[1], lineno, type.c_str());
        return 2;
      }
      const Eigen::Vector3d diag(izz / 2, izz / 2, izz);
      model.appendBodyToJoint(id, pin::Inertia(m, Eigen::Vector3d(cx, cy, 0), diag.asDiagonal()),
                              pin::SE3::Identity());
      ids.push_back(id);
    } else if (tag == "F") {
      std::string name;
      int joint;
      double px, py;
      if (!(s >> name >> joint >> px >> py)) {
        std::fprintf(stderr, "pin_bench: %s:%d: bad frame line\n", argv[1], lineno);
        return 2;
      }
      const pin::JointIndex j = ids.at(static_cast<size_t>(joint));
      tips.push_back(model.addFrame(pin::Frame(name, j, pin::SE3(Eigen::Matrix3d::Identity(),
                                                                  Eigen::Vector3d(px, py, 0)),
                                               pin::OP_FRAME)));
    } else if (tag == "Q") {
      double x;
      while (s >> x) q0.push_back(x);
    }
  }
  if (static_cast<int>(q0.size()) != model.nq) {
    std::fprintf(stderr, "pin_bench: Q has %zu values, the model nq = %d\n", q0.size(), model.nq);
    return 2;
  }
  model.gravity.setZero();
  pin::Data data(model);
  const Eigen::VectorXd q = Eigen::Map<Eigen::VectorXd>(q0.data(), model.nq);
  const Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(model.nv, 0.1, 0.8);
  pin::Data::Matrix6x J(6, model.nv);
  volatile double sink = 0;

  auto crba = [&] { pin::crba(model, data, q); sink = data.M(0, 0); };
  auto nle = [&] { pin::nonLinearEffects(model, data, q, v); sink = data.nle(0); };
  auto jac = [&] {
    pin::computeJointJacobians(model, data, q);
    pin::updateFramePlacements(model, data);
    for (auto f : tips) {
      J.setZero();
      pin::getFrameJacobian(model, data, f, pin::LOCAL_WORLD_ALIGNED, J);
      sink = J(0, 0);
    }
  };
  auto all = [&] { crba(); nle(); jac(); };
  if (count_only) {
    const std::string part = argv[4];
    auto repeat = [&](auto&& fn) { for (long i = 0; i < calls; ++i) fn(); };
    if (part == "crba") repeat(crba);
    else if (part == "nle") repeat(nle);
    else if (part == "jacobians") repeat(jac);
    else if (part == "all") repeat(all);
    else {
      std::fprintf(stderr, "pin_bench: --count-only: unknown part '%s' (crba, nle, jacobians, all)\n", part.c_str());
      return 2;
    }
    std::printf("{\"part\": \"%s\", \"calls\": %ld}\n", part.c_str(), calls);
    return sink == 12345.678 ? 1 : 0;
  }

  std::cout << "{\"samples_ns\": {";
  const char* names[] = {"crba", "nle", "jacobians", "all"};
  std::vector<long long> t(static_cast<size_t>(calls));
  for (int k = 0; k < 4; ++k) {
    auto run = [&](auto&& fn) {
      for (int i = 0; i < 1000; ++i) fn();
      for (long i = 0; i < calls; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        fn();
        t[static_cast<size_t>(i)] = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                        std::chrono::steady_clock::now() - t0).count();
      }
    };
    if (k == 0) run(crba); else if (k == 1) run(nle); else if (k == 2) run(jac); else run(all);
    std::cout << (k ? ", " : "") << "\"" << names[k] << "\": [";
    for (long i = 0; i < calls; ++i) std::cout << (i ? "," : "") << t[static_cast<size_t>(i)];
    std::cout << "]";
  }
  pin::crba(model, data, q);
  Eigen::MatrixXd M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  std::cout << "}, \"crba\": [";
  for (int i = 0; i < model.nv; ++i) {
    std::cout << (i ? ", [" : "[");
    for (int j = 0; j < model.nv; ++j) {
      char buf[40];
      std::snprintf(buf, sizeof buf, "%.17g", M(i, j));
      std::cout << (j ? "," : "") << buf;
    }
    std::cout << "]";
  }
  std::cout << "]}\n";
  return sink == 12345.678 ? 1 : 0;
}
