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
      for (int number = 1; std::getline(in, line); ++number) {
        if (line.empty() || line[0] == '#') continue;
        const std::string where = std::string(argv[2]) + ":" + std::to_string(number) + ": ";
        std::stringstream ss(line);
        std::vector<double> row;
        std::string cell;
        while (std::getline(ss, cell, ',')) {
          size_t used = 0;
          try {
            row.push_back(std::stod(cell, &used));
          } catch (const std::exception&) {
            used = 0;
          }
          if (used == 0) throw std::runtime_error(where + "'" + cell + "' is not a number");
        }
        if (static_cast<Eigen::Index>(row.size()) != 1 + 2 * n)
          throw std::runtime_error(where + "each line needs t, q_a and qdot_a (" + std::to_string(1 + 2 * n) +
                                   " numbers)");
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
    for (size_t i = 0; i < rows.size(); ++i) {
      const auto& row = rows[i];
      for (Eigen::Index j = 0; j < n; ++j) {
        q_a(j) = row[static_cast<size_t>(1 + j)];
        qdot_a(j) = row[static_cast<size_t>(1 + n + j)];
      }
      const projctl::Output* result = nullptr;
      try {
        result = &ctrl.update(row[0], q_a, qdot_a);
      } catch (const std::invalid_argument& exc) {
        // A rejected sample leaves the controller as it was: a real loop would hold its last
        // command and go on; this example says which sample and stops.
        throw std::runtime_error("sample " + std::to_string(i + 1) + " (t = " + std::to_string(row[0]) +
                                 "): " + exc.what());
      }
      const projctl::Output& out = *result;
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
