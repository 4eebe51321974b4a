// A minimal check macro for the C++ unit tests: each failed check prints its line, and the
// program's exit status is the number of failures.
#pragma once

#include <cmath>
#include <cstdio>

namespace projctl_test {
inline int& failures() {
  static int n = 0;
  return n;
}
}  // namespace projctl_test

#define CHECK(cond)                                                        \
  do {                                                                     \
    if (!(cond)) {                                                         \
      std::fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #cond); \
      ++projctl_test::failures();                                          \
    }                                                                      \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                                 \
  do {                                                                                        \
    const double a_ = (a), b_ = (b);                                                          \
    if (!(std::abs(a_ - b_) <= (tol))) {                                                      \
      std::fprintf(stderr, "%s:%d: |%s - %s| = |%.17g - %.17g| > %g\n", __FILE__, __LINE__, #a, #b, a_, b_, \
                   static_cast<double>(tol));                                                 \
      ++projctl_test::failures();                                                             \
    }                                                                                         \
  } while (0)

#define CHECK_THROWS(expr)                          \
  do {                                              \
    bool thrown_ = false;                           \
    try {                                           \
      expr;                                         \
    } catch (const std::invalid_argument&) {        \
      thrown_ = true;                               \
    }                                               \
    CHECK(thrown_ && "expected std::invalid_argument from " #expr); \
  } while (0)
