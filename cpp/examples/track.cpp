// A C++ control loop running projctl's tracking controller without Python.
//
//   track DESCRIPTION [READINGS]
//
// DESCRIPTION: a controller description written by `projctl export` (see
// projctl/description.hpp). READINGS: a CSV of encoder samples, one line per control step,
// "t, q_a..., qdot_a..." [s], [rad], [rad/s]; without it the loop holds the home pose for
// one second at the description's rate. Prints one CSV line per step:
// "t, status, tau_a..." [s], code, [N m].
//
// In a real-time thread, load the description and build the controller before the loop:
// `update` then allocates nothing that depends on the trajectory, and throws only on bad
// readings (a std::invalid_argument, after which the controller is as it was).
#include <projctl/description.hpp>

#include <cstdio>
#include <exception>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::cerr << "usage: track DESCRIPTION [READINGS.csv]\n";
    return 2;
  }
  try {
    projctl::Description d = projctl::load_description(argv[1]);
    projctl::RealtimeController& ctrl = *d.controller;
    const Eigen::Index n = static_cast<Eigen::Index>(d.active.size());
    std::vector<std::vector<double>> rows;
    if (argc == 3) {
      std::ifstream in(argv[2]);
      if (!in) throw std::runtime_error(std::string(argv[2]) + ": cannot open the readings");
      std::string line;
      while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::stringstream ss(line);
        std::vector<double> row;
        std::string cell;
        while (std::getline(ss, cell, ',')) row.push_back(std::stod(cell));
        if (static_cast<Eigen::Index>(row.size()) != 1 + 2 * n)
          throw std::runtime_error(std::string(argv[2]) + ": each line needs t, q_a and qdot_a (" +
                                   std::to_string(1 + 2 * n) + " numbers)");
        rows.push_back(row);
      }
    } else {
      for (int i = 0; i <= static_cast<int>(d.rate); ++i) {
        std::vector<double> row{i / d.rate};
        for (Eigen::Index j = 0; j < n; ++j) row.push_back(d.home(d.active[static_cast<size_t>(j)]));
        for (Eigen::Index j = 0; j < n; ++j) row.push_back(0.0);
        rows.push_back(row);
      }
    }
    projctl::Vec q_a(n), qdot_a(n);
    for (const auto& row : rows) {
      for (Eigen::Index j = 0; j < n; ++j) {
        q_a(j) = row[static_cast<size_t>(1 + j)];
        qdot_a(j) = row[static_cast<size_t>(1 + n + j)];
      }
      const projctl::Output& out = ctrl.update(row[0], q_a, qdot_a);
      std::printf("%.17g,%lld", row[0], static_cast<long long>(out.status));
      for (Eigen::Index j = 0; j < n; ++j) std::printf(",%.17g", out.tau_a(j));
      std::printf("\n");
    }
  } catch (const std::exception& exc) {
    std::cerr << "track: " << exc.what() << "\n";
    return 1;
  }
  return 0;
}
