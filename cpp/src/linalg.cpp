#include "projctl/linalg.hpp"

#include <Eigen/Householder>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "projctl/tolerance.hpp"

namespace projctl {

// Two builds of a kernel, chosen at load time (AVX2 with FMA where the processor has them,
// SSE2 otherwise), only on x86-64 with a compiler that has target_clones and ifuncs (GCC,
// Clang on glibc); every other architecture and compiler compiles the portable default.
#if defined(__x86_64__) && defined(__linux__) && defined(__has_attribute)
#if __has_attribute(target_clones)
#define PROJCTL_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
#endif
#ifndef PROJCTL_CLONES
#define PROJCTL_CLONES
#endif

namespace {

// Above this many columns a QR factorization first reduces B to its n x n triangular factor
// (the same singular values), on which the Jacobi sweeps converge in fewer sweeps.
constexpr Eigen::Index kPreconditionCols = 6;

// A column below this times ||B||_F is numerically zero: the sweeps leave it unrotated.
constexpr double kNegligibleColumn = 1e-16;

// The largest subspace singular_extremes iterates on: its k smallest right singular vectors.
constexpr Eigen::Index kExtremesSubspace = 3;

// [x, y] <- [c x - s y, s x + c y] over len entries: one plane rotation of two columns
// (inlined into each compiled variant of its callers).
inline __attribute__((always_inline)) void rotate_columns(double* x, double* y, Eigen::Index len, double c,
                                                          double s) {
#pragma omp simd
  for (Eigen::Index r = 0; r < len; ++r) {
    const double u = x[r], v = y[r];
    x[r] = c * u - s * v;
    y[r] = s * u + c * v;
  }
}

// The Jacobi rotation that makes columns of squared norms alpha, beta and cross product gamma
// orthogonal: t = tan(theta) (the smaller root), c, s; the new squared norms are
// alpha - t gamma and beta + t gamma.
inline __attribute__((always_inline)) void jacobi_angle(double alpha, double beta, double gamma, double& t, double& c,
                                                        double& s) {
  const double zeta = (beta - alpha) / (2.0 * gamma);
  t = (zeta >= 0.0 ? 1.0 : -1.0) / (std::abs(zeta) + std::sqrt(1.0 + zeta * zeta));
  c = 1.0 / std::sqrt(1.0 + t * t);
  s = c * t;
}

// The sweeps of one-sided (Hestenes) Jacobi on the n columns of X (m x n, column-major):
// rotations make them orthogonal, and Y (n x n, where given) follows the same rotations.
// d[j] returns ||x_j||^2.
//
// The pairs come in the round-robin order: each of a sweep's n - 1 rounds (n even; an odd n
// gets a column that is never rotated) pairs every column with another, so a round's
// rotations are independent. The rotation angles of a round (divisions and square roots, whose
// latency bounds a cyclic sweep, where each rotation waits for the one before) are then
// computed side by side. It is a parallel Jacobi ordering, with the same convergence as the
// cyclic one. Plain loops over contiguous columns, compiled twice (AVX2 with FMA where the
// processor has them, SSE2 otherwise) and chosen at load time: no Eigen type is compiled for
// the other instruction set, so the build's Eigen layouts stay those of the pin wheel.
// `slots` holds 2 (n + 1) indices, `pairs` 4 (n + 1) / 2 doubles.
PROJCTL_CLONES
void jacobi_sweeps(double* X, Eigen::Index m, double* Y, Eigen::Index n, double* d, Eigen::Index* slots,
                   double* pairs) {
  const Eigen::Index ld = m;
  const Eigen::Index ne = n + (n & 1), half = ne / 2;
  Eigen::Index* order = slots;
  Eigen::Index* pp = slots + ne;
  double* gam = pairs;
  double* tn = pairs + half;
  double* cs = pairs + 2 * half;
  double* sn = pairs + 3 * half;
  double tiny = 0.0;
  for (int sweep = 0; sweep < 60; ++sweep) {
    double fro2 = 0.0;
    for (Eigen::Index j = 0; j < n; ++j) {
      const double* x = X + j * ld;
      double s = 0.0;
#pragma omp simd reduction(+ : s)
      for (Eigen::Index i = 0; i < m; ++i) s += x[i] * x[i];
      d[j] = s;
      fro2 += s;
    }
    // columns below 1e-16 ||B|| are numerically zero: leave them (||B||_F from the first
    // sweep's norms; rotations keep it)
    if (sweep == 0) tiny = kNegligibleColumn * kNegligibleColumn * fro2;
    for (Eigen::Index j = 0; j < ne; ++j) order[j] = j;
    bool rotated = false;
    for (Eigen::Index round = 0; round + 1 < ne; ++round) {
      Eigen::Index k = 0;
      for (Eigen::Index i = 0; i < half; ++i) {
        const Eigen::Index a = order[i], b = order[ne - 1 - i];
        if (a >= n || b >= n) continue;  // the odd column out
        const Eigen::Index p = a < b ? a : b, q = a < b ? b : a;
        const double alpha = d[p], beta = d[q];
        if (alpha <= tiny || beta <= tiny) continue;
        const double* xp = X + p * ld;
        const double* xq = X + q * ld;
        double gamma = 0.0;
#pragma omp simd reduction(+ : gamma)
        for (Eigen::Index r = 0; r < m; ++r) gamma += xp[r] * xq[r];
        if (std::abs(gamma) <= 1e-15 * std::sqrt(alpha * beta)) continue;
        pp[2 * k] = p;
        pp[2 * k + 1] = q;
        gam[k] = gamma;
        ++k;
      }
      for (Eigen::Index i = 0; i < k; ++i) jacobi_angle(d[pp[2 * i]], d[pp[2 * i + 1]], gam[i], tn[i], cs[i], sn[i]);
      for (Eigen::Index i = 0; i < k; ++i) {
        const Eigen::Index p = pp[2 * i], q = pp[2 * i + 1];
        double* xp = X + p * ld;
        double* xq = X + q * ld;
        rotate_columns(xp, xq, m, cs[i], sn[i]);  // and the same on V's columns
        if (Y) rotate_columns(Y + p * n, Y + q * n, n, cs[i], sn[i]);
        d[p] -= tn[i] * gam[i];
        d[q] += tn[i] * gam[i];
      }
      rotated = rotated || k > 0;
      // the next round: slot 0 stays, the others move one place
      const Eigen::Index last = order[ne - 1];
      for (Eigen::Index j = ne - 1; j > 1; --j) order[j] = order[j - 1];
      if (ne > 1) order[1] = last;
    }
    if (!rotated) break;
  }
}

// c_j[i] -= f_j v[i] over rows [from, to) of four columns at once, on one load of v: the
// trailing updates of lu_factor and qr_factor (at a control step's sizes a loop's overhead, not
// its arithmetic, sets the pace).
inline __attribute__((always_inline)) void subtract_four(const double* v, Eigen::Index from, Eigen::Index to,
                                                         double* c0, double* c1, double* c2, double* c3, double f0,
                                                         double f1, double f2, double f3) {
#pragma omp simd
  for (Eigen::Index i = from; i < to; ++i) {
    const double x = v[i];
    c0[i] -= f0 * x;
    c1[i] -= f1 * x;
    c2[i] -= f2 * x;
    c3[i] -= f3 * x;
  }
}

// The right-looking elimination of SmallLU on the n x n column-major a: piv[k] is the row
// swapped with row k. Plain loops over contiguous columns, the trailing ones four at a time
// (subtract_four), compiled like jacobi_sweeps.
PROJCTL_CLONES
void lu_factor(double* a, Eigen::Index n, Eigen::Index* piv) {
  for (Eigen::Index k = 0; k < n; ++k) {
    double* ck = a + k * n;
    Eigen::Index p = k;
    double best = std::abs(ck[k]);
    for (Eigen::Index i = k + 1; i < n; ++i)
      if (std::abs(ck[i]) > best) {
        best = std::abs(ck[i]);
        p = i;
      }
    piv[k] = p;
    if (p != k)
      for (Eigen::Index j = 0; j < n; ++j) std::swap(a[k + j * n], a[p + j * n]);
    const double inv = 1.0 / ck[k];
#pragma omp simd
    for (Eigen::Index i = k + 1; i < n; ++i) ck[i] *= inv;
    Eigen::Index j = k + 1;
    for (; j + 4 <= n; j += 4) {  // four trailing columns a loop, on one load of column k
      double* c0 = a + j * n;
      double *c1 = c0 + n, *c2 = c1 + n, *c3 = c2 + n;
      subtract_four(ck, k + 1, n, c0, c1, c2, c3, c0[k], c1[k], c2[k], c3[k]);
    }
    for (; j < n; ++j) {
      double* cj = a + j * n;
      const double f = cj[k];
#pragma omp simd
      for (Eigen::Index i = k + 1; i < n; ++i) cj[i] -= ck[i] * f;
    }
  }
}

// The substitutions of triangular_solve, four columns of T at a time. A step's chain of
// dependent operations (each solved entry waits for the one before) then runs through a 4 x 4
// diagonal block held in registers, and the rest of the block's work is independent: where T
// is taken as stored (kLower, kUnitLower, kUpper), one update of the rest of x by the block's
// four columns; transposed, four dot products of its columns with the solved part of x, ahead
// of the block. The inner loops run over contiguous columns of T, and each column of B is
// taken inside a block, so that the columns' chains overlap. The pivots' reciprocals are off
// the chains. Compiled like jacobi_sweeps (the kernels inlined into each clone).

template <bool unit>
inline __attribute__((always_inline)) double reciprocal(double pivot) {
  return unit ? 1.0 : 1.0 / pivot;
}

// L x = b, forward, L's columns as stored.
template <bool unit>
inline __attribute__((always_inline)) void lower_by_columns(const double* T, Eigen::Index n, Eigen::Index ldt,
                                                            double* B, Eigen::Index k, Eigen::Index ldb) {
  Eigen::Index c = 0;
  for (; c + 4 <= n; c += 4) {
    const double* t0 = T + c * ldt;
    const double *t1 = t0 + ldt, *t2 = t1 + ldt, *t3 = t2 + ldt;
    const double d0 = reciprocal<unit>(t0[c]), d1 = reciprocal<unit>(t1[c + 1]), d2 = reciprocal<unit>(t2[c + 2]),
                 d3 = reciprocal<unit>(t3[c + 3]);
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      const double x0 = x[c] * d0;
      const double x1 = (x[c + 1] - x0 * t0[c + 1]) * d1;
      const double x2 = (x[c + 2] - x0 * t0[c + 2] - x1 * t1[c + 2]) * d2;
      const double x3 = (x[c + 3] - x0 * t0[c + 3] - x1 * t1[c + 3] - x2 * t2[c + 3]) * d3;
      x[c] = x0;
      x[c + 1] = x1;
      x[c + 2] = x2;
      x[c + 3] = x3;
#pragma omp simd
      for (Eigen::Index i = c + 4; i < n; ++i) x[i] -= (x0 * t0[i] + x1 * t1[i]) + (x2 * t2[i] + x3 * t3[i]);
    }
  }
  for (; c < n; ++c) {
    const double* t = T + c * ldt;
    const double d = reciprocal<unit>(t[c]);
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      const double f = x[c] *= d;
      for (Eigen::Index i = c + 1; i < n; ++i) x[i] -= f * t[i];
    }
  }
}

// U x = b, backward, U's columns as stored.
inline __attribute__((always_inline)) void upper_by_columns(const double* T, Eigen::Index n, Eigen::Index ldt,
                                                            double* B, Eigen::Index k, Eigen::Index ldb) {
  Eigen::Index c = n;
  for (; c >= 4; c -= 4) {  // columns a .. a + 3
    const Eigen::Index a = c - 4;
    const double* t0 = T + a * ldt;
    const double *t1 = t0 + ldt, *t2 = t1 + ldt, *t3 = t2 + ldt;
    const double d0 = 1.0 / t0[a], d1 = 1.0 / t1[a + 1], d2 = 1.0 / t2[a + 2], d3 = 1.0 / t3[a + 3];
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      const double x3 = x[a + 3] * d3;
      const double x2 = (x[a + 2] - x3 * t3[a + 2]) * d2;
      const double x1 = (x[a + 1] - x3 * t3[a + 1] - x2 * t2[a + 1]) * d1;
      const double x0 = (x[a] - x3 * t3[a] - x2 * t2[a] - x1 * t1[a]) * d0;
      x[a] = x0;
      x[a + 1] = x1;
      x[a + 2] = x2;
      x[a + 3] = x3;
#pragma omp simd
      for (Eigen::Index i = 0; i < a; ++i) x[i] -= (x0 * t0[i] + x1 * t1[i]) + (x2 * t2[i] + x3 * t3[i]);
    }
  }
  for (; c > 0; --c) {
    const Eigen::Index a = c - 1;
    const double* t = T + a * ldt;
    const double d = 1.0 / t[a];
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      const double f = x[a] *= d;
      for (Eigen::Index i = 0; i < a; ++i) x[i] -= f * t[i];
    }
  }
}

// U^T x = b, forward: x_c = (b_c - sum_{i < c} U_ic x_i) / U_cc, a dot product with U's column c.
inline __attribute__((always_inline)) void upper_transposed(const double* T, Eigen::Index n, Eigen::Index ldt,
                                                            double* B, Eigen::Index k, Eigen::Index ldb) {
  Eigen::Index c = 0;
  for (; c + 4 <= n; c += 4) {
    const double* t0 = T + c * ldt;
    const double *t1 = t0 + ldt, *t2 = t1 + ldt, *t3 = t2 + ldt;
    const double d0 = 1.0 / t0[c], d1 = 1.0 / t1[c + 1], d2 = 1.0 / t2[c + 2], d3 = 1.0 / t3[c + 3];
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
#pragma omp simd reduction(+ : s0, s1, s2, s3)
      for (Eigen::Index i = 0; i < c; ++i) {
        const double xi = x[i];
        s0 += t0[i] * xi;
        s1 += t1[i] * xi;
        s2 += t2[i] * xi;
        s3 += t3[i] * xi;
      }
      const double x0 = (x[c] - s0) * d0;
      const double x1 = (x[c + 1] - s1 - t1[c] * x0) * d1;
      const double x2 = (x[c + 2] - s2 - t2[c] * x0 - t2[c + 1] * x1) * d2;
      const double x3 = (x[c + 3] - s3 - t3[c] * x0 - t3[c + 1] * x1 - t3[c + 2] * x2) * d3;
      x[c] = x0;
      x[c + 1] = x1;
      x[c + 2] = x2;
      x[c + 3] = x3;
    }
  }
  for (; c < n; ++c) {
    const double* t = T + c * ldt;
    const double d = 1.0 / t[c];
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      double s = 0.0;
      for (Eigen::Index i = 0; i < c; ++i) s += t[i] * x[i];
      x[c] = (x[c] - s) * d;
    }
  }
}

// L^T x = b, backward: x_c = (b_c - sum_{i > c} L_ic x_i) / L_cc, a dot product with L's column c.
template <bool unit>
inline __attribute__((always_inline)) void lower_transposed(const double* T, Eigen::Index n, Eigen::Index ldt,
                                                            double* B, Eigen::Index k, Eigen::Index ldb) {
  Eigen::Index c = n;
  for (; c >= 4; c -= 4) {  // columns a .. a + 3, after the solved x_c .. x_n-1
    const Eigen::Index a = c - 4;
    const double* t0 = T + a * ldt;
    const double *t1 = t0 + ldt, *t2 = t1 + ldt, *t3 = t2 + ldt;
    const double d0 = reciprocal<unit>(t0[a]), d1 = reciprocal<unit>(t1[a + 1]), d2 = reciprocal<unit>(t2[a + 2]),
                 d3 = reciprocal<unit>(t3[a + 3]);
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
#pragma omp simd reduction(+ : s0, s1, s2, s3)
      for (Eigen::Index i = c; i < n; ++i) {
        const double xi = x[i];
        s0 += t0[i] * xi;
        s1 += t1[i] * xi;
        s2 += t2[i] * xi;
        s3 += t3[i] * xi;
      }
      const double x3 = (x[a + 3] - s3) * d3;
      const double x2 = (x[a + 2] - s2 - t2[a + 3] * x3) * d2;
      const double x1 = (x[a + 1] - s1 - t1[a + 2] * x2 - t1[a + 3] * x3) * d1;
      const double x0 = (x[a] - s0 - t0[a + 1] * x1 - t0[a + 2] * x2 - t0[a + 3] * x3) * d0;
      x[a] = x0;
      x[a + 1] = x1;
      x[a + 2] = x2;
      x[a + 3] = x3;
    }
  }
  for (; c > 0; --c) {
    const Eigen::Index a = c - 1;
    const double* t = T + a * ldt;
    const double d = reciprocal<unit>(t[a]);
    for (Eigen::Index j = 0; j < k; ++j) {
      double* x = B + j * ldb;
      double s = 0.0;
      for (Eigen::Index i = c; i < n; ++i) s += t[i] * x[i];
      x[a] = (x[a] - s) * d;
    }
  }
}

PROJCTL_CLONES
void substitute(const double* T, Eigen::Index n, Eigen::Index ldt, int which, double* B, Eigen::Index k,
                Eigen::Index ldb) {
  switch (static_cast<Triangle>(which)) {
    case Triangle::kLower:
      lower_by_columns<false>(T, n, ldt, B, k, ldb);
      break;
    case Triangle::kUnitLower:
      lower_by_columns<true>(T, n, ldt, B, k, ldb);
      break;
    case Triangle::kUpper:
      upper_by_columns(T, n, ldt, B, k, ldb);
      break;
    case Triangle::kLowerTransposed:
      lower_transposed<false>(T, n, ldt, B, k, ldb);
      break;
    case Triangle::kUnitLowerTransposed:
      lower_transposed<true>(T, n, ldt, B, k, ldb);
      break;
    case Triangle::kUpperTransposed:
      upper_transposed(T, n, ldt, B, k, ldb);
      break;
  }
}

// X <- X L^-T: column j of X L^T = S is sum_{c <= j} L(j, c) x_c, so x_j follows from the
// columns before it (updates along X's contiguous columns). Compiled like jacobi_sweeps.
PROJCTL_CLONES
void right_substitute(const double* L, Eigen::Index n, double* X, Eigen::Index N) {
  for (Eigen::Index j = 0; j < n; ++j) {
    double* xj = X + j * N;
    for (Eigen::Index c = 0; c < j; ++c) {
      const double f = L[j + c * n];
      const double* xc = X + c * N;
#pragma omp simd
      for (Eigen::Index i = 0; i < N; ++i) xj[i] -= f * xc[i];
    }
    const double inv = 1.0 / L[j + j * n];
#pragma omp simd
    for (Eigen::Index i = 0; i < N; ++i) xj[i] *= inv;
  }
}

// The Cholesky factorization of the n x n column-major a in place (its lower triangle), four
// columns at a time: a panel of four is factored left-looking (each column updated by the
// panel's earlier ones, then scaled by its pivot), then the trailing lower triangle takes the
// panel's rank-4 update in one loop a column (four right-looking steps took four). False at a
// squared pivot not above `floor`. Compiled like jacobi_sweeps.
PROJCTL_CLONES
bool cholesky_factor(double* a, Eigen::Index n, double floor) {
  for (Eigen::Index k = 0; k < n; k += 4) {
    const Eigen::Index w = std::min<Eigen::Index>(4, n - k);
    for (Eigen::Index p = k; p < k + w; ++p) {
      double* cp = a + p * n;
      for (Eigen::Index q = k; q < p; ++q) {
        const double* cq = a + q * n;
        const double f = cq[p];
#pragma omp simd
        for (Eigen::Index i = p; i < n; ++i) cp[i] -= f * cq[i];
      }
      const double pivot = cp[p];
      if (!(pivot > floor)) return false;
      const double d = std::sqrt(pivot);
      cp[p] = d;
      const double inv = 1.0 / d;
#pragma omp simd
      for (Eigen::Index i = p + 1; i < n; ++i) cp[i] *= inv;
    }
    if (w < 4) break;  // (the last panel: nothing trails it)
    const double* c0 = a + k * n;
    const double *c1 = c0 + n, *c2 = c1 + n, *c3 = c2 + n;
    for (Eigen::Index j = k + 4; j < n; ++j) {
      double* cj = a + j * n;
      const double f0 = c0[j], f1 = c1[j], f2 = c2[j], f3 = c3[j];
#pragma omp simd
      for (Eigen::Index i = j; i < n; ++i) cj[i] -= (f0 * c0[i] + f1 * c1[i]) + (f2 * c2[i] + f3 * c3[i]);
    }
  }
  return true;
}

// The Householder elimination of SmallQR on the m x n column-major a (m >= n): column k's
// reflector zeroes a(k+1:, k); tau[k] its scale. Plain loops, the trailing columns four at a
// time (as in lu_factor), compiled like jacobi_sweeps.
PROJCTL_CLONES
void qr_factor(double* a, Eigen::Index m, Eigen::Index n, double* tau) {
  for (Eigen::Index k = 0; k < n; ++k) {
    double* ck = a + k * m;
    double rest = 0.0;
#pragma omp simd reduction(+ : rest)
    for (Eigen::Index i = k + 1; i < m; ++i) rest += ck[i] * ck[i];
    const double alpha = ck[k];
    if (rest == 0.0) {  // nothing below the diagonal: no reflection
      tau[k] = 0.0;
      continue;
    }
    const double beta = alpha >= 0.0 ? -std::sqrt(alpha * alpha + rest) : std::sqrt(alpha * alpha + rest);
    tau[k] = (beta - alpha) / beta;
    const double scale = 1.0 / (alpha - beta);
#pragma omp simd
    for (Eigen::Index i = k + 1; i < m; ++i) ck[i] *= scale;
    ck[k] = beta;
    const double t = tau[k];
    Eigen::Index j = k + 1;
    for (; j + 4 <= n; j += 4) {  // four trailing columns a loop, on one load of the reflector
      double* c0 = a + j * m;
      double *c1 = c0 + m, *c2 = c1 + m, *c3 = c2 + m;
      double s0 = c0[k], s1 = c1[k], s2 = c2[k], s3 = c3[k];
#pragma omp simd reduction(+ : s0, s1, s2, s3)
      for (Eigen::Index i = k + 1; i < m; ++i) {
        const double v = ck[i];
        s0 += v * c0[i];
        s1 += v * c1[i];
        s2 += v * c2[i];
        s3 += v * c3[i];
      }
      s0 *= t;
      s1 *= t;
      s2 *= t;
      s3 *= t;
      c0[k] -= s0;
      c1[k] -= s1;
      c2[k] -= s2;
      c3[k] -= s3;
      subtract_four(ck, k + 1, m, c0, c1, c2, c3, s0, s1, s2, s3);
    }
    for (; j < n; ++j) {
      double* cj = a + j * m;
      double s = cj[k];
#pragma omp simd reduction(+ : s)
      for (Eigen::Index i = k + 1; i < m; ++i) s += ck[i] * cj[i];
      s *= t;
      cj[k] -= s;
#pragma omp simd
      for (Eigen::Index i = k + 1; i < m; ++i) cj[i] -= s * ck[i];
    }
  }
}

// One-sided (Hestenes) Jacobi on the columns of W (m x n, m >= n): rotations make the columns
// orthogonal, W V = U diag(s). On return W holds U diag(s); V (if given) the rotations. For
// the small matrices of a control step it is faster than bidiagonalization, and accurate to
// high relative precision on tiny singular values, which makes the rank decision reliable.
// V, where given, must hold the orthogonal matrix W was multiplied by (the identity for a cold
// start); the rotations are applied to it.
void hestenes(Mat& W, Mat* V, Vec& d, SvdWork& w) {
  const Eigen::Index m = W.rows(), n = W.cols();
  d.resize(n);
  // (the rounds' scratch only grows: one SvdWork serves the margin's Rayleigh-Ritz on k
  // columns and its fallback SVD on n, which would reallocate it at every switch)
  if (w.slots.size() < static_cast<size_t>(2 * (n + 1))) w.slots.resize(static_cast<size_t>(2 * (n + 1)));
  if (w.pairs.size() < 2 * (n + 1)) w.pairs.resize(2 * (n + 1));
  jacobi_sweeps(W.data(), m, V ? V->data() : nullptr, n, d.data(), w.slots.data(), w.pairs.data());
}

// The columns of Q (n x n) that belong to numerically zero columns of W (norms(j) at most
// kNegligibleColumn ||W||_F, which the sweeps leave unrotated: their directions are rounding) replaced so
// that Q is orthogonal. V must be, as the warm start of the next SVD: a column there that is
// not orthogonal to the others loses a direction of the next matrix.
void complete_orthonormal(Mat& Q, const Vec& norms) {
  const Eigen::Index n = Q.cols();
  const double tiny = kNegligibleColumn * norms.norm();
  for (Eigen::Index j = 0; j < n; ++j) {
    if (norms(j) > tiny) continue;
    for (Eigen::Index e = 0; e < n; ++e) {
      Vec v = Vec::Unit(n, e);  // (allocates: only for a matrix with a zero singular value)
      for (int twice = 0; twice < 2; ++twice)
        for (Eigen::Index p = 0; p < n; ++p)
          if (p != j && (norms(p) > tiny || p < j)) v -= Q.col(p).dot(v) * Q.col(p);
      if (v.norm() > 0.5) {
        Q.col(j) = v / v.norm();
        break;
      }
    }
  }
}

void svd_tall(const MatRef& B, bool vectors, Mat& U, Vec& s, Mat& V, Mat* warm, SvdWork& w) {
  const Eigen::Index m = B.rows(), n = B.cols();
  const bool warm_start = warm && warm->rows() == n && warm->cols() == n;
  const bool need = vectors || warm;
  if (warm_start) {
    w.W.noalias() = B * (*warm);
    w.Vr = *warm;
    hestenes(w.W, &w.Vr, w.d, w);
  } else if (n >= kPreconditionCols) {
    // B P = Q R with column pivoting; the sweeps run on the columns of R^T, which are
    // nearly orthogonal already (Drmac and Veselic): R^T = U' S V'^T, so B = (Q V') S (P U')^T.
    w.qr.compute(B);
    w.W = w.qr.matrixQR().topRows(n).triangularView<Eigen::Upper>().transpose();
    if (need) w.Vr.setIdentity(n, n);
    hestenes(w.W, need ? &w.Vr : nullptr, w.d, w);
    if (need) {
      w.Qv.setZero(m, n);
      w.Qv.topRows(n) = w.Vr;
      w.Qv.applyOnTheLeft(w.qr.householderQ());  // Q V' = U_B
      w.PU.resize(n, n);
      w.norms.resize(n);
      for (Eigen::Index j = 0; j < n; ++j) {
        w.norms(j) = w.W.col(j).norm();
        if (w.norms(j) > 0.0)
          w.PU.col(j) = w.W.col(j) / w.norms(j);
        else
          w.PU.col(j).setZero();
      }
      complete_orthonormal(w.PU, w.norms);
      w.Vr = w.qr.colsPermutation() * w.PU;  // P U' = V_B
      w.W.noalias() = w.Qv * w.norms.asDiagonal();  // U_B S
    }
  } else {
    w.W = B;
    if (need) w.Vr.setIdentity(n, n);
    hestenes(w.W, need ? &w.Vr : nullptr, w.d, w);
  }
  w.sv.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) w.sv(j) = w.W.col(j).norm();
  w.order.resize(static_cast<size_t>(n));
  std::iota(w.order.begin(), w.order.end(), 0);
  const Vec& sv = w.sv;
  // decreasing singular values, ties in column order (an insertion sort: stable, and unlike
  // std::stable_sort it allocates no buffer)
  for (size_t i = 1; i < w.order.size(); ++i)
    for (size_t k = i; k > 0 && sv(w.order[k]) > sv(w.order[k - 1]); --k) std::swap(w.order[k], w.order[k - 1]);
  s.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) s(j) = sv(w.order[static_cast<size_t>(j)]);
  if (warm) {
    warm->resize(n, n);
    for (Eigen::Index jj = 0; jj < n; ++jj) warm->col(jj) = w.Vr.col(w.order[static_cast<size_t>(jj)]);
  }
  if (!vectors) return;
  U.resize(m, n);
  V.resize(n, n);
  for (Eigen::Index jj = 0; jj < n; ++jj) {
    const Eigen::Index j = w.order[static_cast<size_t>(jj)];
    V.col(jj) = w.Vr.col(j);
    if (sv(j) > 0.0)
      U.col(jj) = w.W.col(j) / sv(j);
    else
      U.col(jj).setZero();
  }
}

// The thin SVD of B: U (m x kk), s (kk, decreasing), V (n x kk), kk = min(m, n). With `warm`
// (the right singular vectors of the previous call on a matrix of the same shape, or empty),
// the sweeps start from them: a control step's matrices move little from one sample to the
// next, so one or two sweeps converge instead of eight. The result is the SVD to rounding
// either way (Jacobi converges from any orthogonal start); `warm` is updated.
void svd(const MatRef& B, bool vectors, Mat& U, Vec& s, Mat& V, Mat* warm, SvdWork& w) {
  if (B.rows() < B.cols()) {  // B^T = V S U^T
    w.Bt = B.transpose();
    svd_tall(w.Bt, vectors, V, s, U, warm, w);
  } else {
    svd_tall(B, vectors, U, s, V, warm, w);
  }
}

Eigen::Index count_rank(const Vec& s, double rtol) {
  if (s.size() == 0) return 0;
  const double tol = threshold(s(0), rtol);
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s(i) > tol) ++k;
  return k;
}

// An orthonormal basis (N x (N - k)) of the complement of the k orthonormal columns of U.
Mat complement(const Mat& U) {
  const Eigen::Index N = U.rows(), k = U.cols();
  if (k == 0) return Mat::Identity(N, N);
  SmallQR qr;
  qr.compute(U);
  Mat Z = Mat::Zero(N, N - k);
  Z.bottomRows(N - k).setIdentity();
  qr.apply_q(Z);  // Q [0; I]
  return Z;
}

}  // namespace

void thin_svd(const MatRef& B, double rtol, Mat* warm, SvdWork& w, ThinSvd& out) {
  if (B.size() == 0) {
    out.U.resize(B.rows(), 0);
    out.s.resize(0);
    out.V.resize(B.cols(), 0);
    out.all.resize(0);
    out.rank = 0;
    return;
  }
  svd(B, true, w.U, out.all, w.V, warm, w);
  out.rank = count_rank(out.all, rtol);
  out.U = w.U.leftCols(out.rank);
  out.s = out.all.head(out.rank);
  out.V = w.V.leftCols(out.rank);
}

ThinSvd thin_svd(const Mat& B, double rtol, Mat* warm) {
  SvdWork work;
  ThinSvd out;
  thin_svd(B, rtol, warm, work, out);
  return out;
}

void singular_values(const MatRef& B, Mat* warm, SvdWork& w, Vec& s) {
  if (B.size() == 0) {
    s.resize(0);
    return;
  }
  svd(B, false, w.U, s, w.V, warm, w);
}

Vec singular_values(const Mat& B, Mat* warm) {
  SvdWork work;
  Vec s;
  singular_values(B, warm, work, s);
  return s;
}

namespace {
double inverse_bound(const Mat& T, Eigen::Index k, Mat& Rinv);

// rest <- the indices 0..n-1 outside `set`, increasing; false where `set` has an index out of
// range or twice (rest is then empty).
bool complement(const std::vector<int>& set, Eigen::Index n, std::vector<int>& rest) {
  rest.clear();
  std::vector<char> in(static_cast<size_t>(n), 0);
  for (int c : set) {
    if (c < 0 || c >= n || in[static_cast<size_t>(c)]) return false;
    in[static_cast<size_t>(c)] = 1;
  }
  for (Eigen::Index c = 0; c < n; ++c)
    if (!in[static_cast<size_t>(c)]) rest.push_back(static_cast<int>(c));
  return true;
}

// The r x c block at the top left of `buf`, which only grows: a scratch matrix whose shape
// moves from leg to leg is then not allocated again at every step.
Eigen::Block<Mat> scratch(Mat& buf, Eigen::Index r, Eigen::Index c) {
  if (buf.rows() < r || buf.cols() < c) buf.resize(std::max(buf.rows(), r), std::max(buf.cols(), c));
  return buf.topLeftCorner(r, c);
}
}  // namespace

bool HubQR::compute(const MatRef& B, const std::vector<int>& hub) {
  valid_ = false;
  const Eigen::Index r = B.rows(), m = B.cols(), h = static_cast<Eigen::Index>(hub.size());
  if (h == 0 || h > m || r < m) return false;
  if (key_ != hub || static_cast<Eigen::Index>(rest_.size() + hub.size()) != m) {
    key_.clear();
    if (!complement(hub, m, rest_)) return false;
    key_ = hub;
  }
  const auto nr = static_cast<Eigen::Index>(rest_.size());
  Brest_.resize(r, nr);
  for (Eigen::Index j = 0; j < nr; ++j) Brest_.col(j) = B.col(rest_[static_cast<size_t>(j)]);
  blocks_.update(Brest_);
  const ColumnBlocks& bl = blocks_;
  const size_t k = bl.size();
  Eigen::Index c = 0, covered = 0;
  for (size_t b = 0; b < k; ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    if (rb < mb) return false;
    c += rb - mb;
    covered += rb;
  }
  c += r - covered;  // the rows on H alone
  if (c < h) return false;
  free_rows_.clear();
  seen_.assign(static_cast<size_t>(r), 0);
  for (const auto& rows : bl.rows)
    for (int i : rows) seen_[static_cast<size_t>(i)] = 1;
  for (Eigen::Index i = 0; i < r; ++i)
    if (!seen_[static_cast<size_t>(i)]) free_rows_.push_back(static_cast<int>(i));
  qrs_.resize(k);
  T_.resize(k);
  cols_.resize(k);
  C_.resize(c, h);
  order_.clear();
  Eigen::Index ci = 0;
  for (size_t b = 0; b < k; ++b) {
    std::vector<int>& cols = cols_[b];
    cols.clear();
    for (int j : bl.cols[b]) cols.push_back(rest_[static_cast<size_t>(j)]);
    order_.insert(order_.end(), cols.begin(), cols.end());
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(cols.size());
    qrs_[b].compute(Brest_(indices(bl.rows[b]), indices(bl.cols[b])));
    T_[b] = B(indices(bl.rows[b]), indices(hub));
    qrs_[b].apply_qt(T_[b]);
    C_.middleRows(ci, rb - mb) = T_[b].bottomRows(rb - mb);
    ci += rb - mb;
  }
  for (int i : free_rows_) C_.row(ci++) = B(i, indices(hub));
  order_.insert(order_.end(), hub.begin(), hub.end());
  cqr_.compute(C_);
  R_.setZero(m, m);
  Eigen::Index o = 0;
  for (size_t b = 0; b < k; ++b) {
    const auto mb = static_cast<Eigen::Index>(cols_[b].size());
    R_.block(o, o, mb, mb) = qrs_[b].matrix().topRows(mb).triangularView<Eigen::Upper>();
    R_.block(o, m - h, mb, h) = T_[b].topRows(mb);
    o += mb;
  }
  R_.bottomRightCorner(h, h) = cqr_.matrix().topRows(h).triangularView<Eigen::Upper>();
  valid_ = true;
  return true;
}

void HubQR::gather(const MatRef& B, Mat& out) const {
  out.resize(B.rows(), static_cast<Eigen::Index>(order_.size()));
  for (size_t j = 0; j < order_.size(); ++j) out.col(static_cast<Eigen::Index>(j)) = B.col(order_[j]);
}

void HubQR::solve(const VecRef& y, Vec& x) {
  const ColumnBlocks& bl = blocks_;
  const Eigen::Index m = R_.rows(), h = static_cast<Eigen::Index>(key_.size());
  gamma_.resize(C_.rows());
  betas_.resize(bl.size());
  Eigen::Index ci = 0;
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(cols_[b].size());
    Vec& beta = betas_[b];
    beta = y(indices(bl.rows[b]));
    qrs_[b].apply_qt(beta);
    gamma_.segment(ci, rb - mb) = beta.tail(rb - mb);
    ci += rb - mb;
  }
  for (int i : free_rows_) gamma_(ci++) = y(i);
  cqr_.apply_qt(gamma_);
  xh_ = gamma_.head(h);
  triangular_solve(cqr_.matrix(), Triangle::kUpper, xh_);
  x.resize(m);
  x(indices(key_)) = xh_;
  xb_.resize(m);
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto mb = static_cast<Eigen::Index>(cols_[b].size());
    auto xb = xb_.head(mb);
    xb = betas_[b].head(mb);
    xb.noalias() -= T_[b].topRows(mb) * xh_;
    triangular_solve(qrs_[b].matrix(), Triangle::kUpper, xb);
    x(indices(cols_[b])) = xb;
  }
}

GramFactor factor_gram(const MatRef& B, SmallLU& lu, SmallQR& qr) {
  GramFactor f;
  if (B.rows() == B.cols()) {
    lu.compute(B);
    f.lu = &lu;
  } else if (B.rows() > B.cols()) {
    qr.compute(B);
    f.qr = &qr;
  }
  return f;
}

namespace {

// X <- (B^T B)^-1 X through the factorization of B (see GramFactor).
void gram_solve(const GramFactor& f, Mat& X) {
  if (f.lu) {
    triangular_solve(f.lu->matrix(), Triangle::kUpperTransposed, X);
    triangular_solve(f.lu->matrix(), Triangle::kUnitLowerTransposed, X);
    triangular_solve(f.lu->matrix(), Triangle::kUnitLower, X);
    triangular_solve(f.lu->matrix(), Triangle::kUpper, X);
  } else {
    const Mat& R = f.r ? *f.r : f.qr->matrix();
    triangular_solve(R, Triangle::kUpperTransposed, X);
    triangular_solve(R, Triangle::kUpper, X);
  }
}

// Orthonormal columns by modified Gram-Schmidt, twice (to rounding for any k columns that are
// not nearly dependent); false where a column is zero or not finite.
bool orthonormalize(Mat& X) {
  for (int twice = 0; twice < 2; ++twice)
    for (Eigen::Index c = 0; c < X.cols(); ++c) {
      for (Eigen::Index p = 0; p < c; ++p) X.col(c) -= X.col(p).dot(X.col(c)) * X.col(p);
      const double size = X.col(c).norm();
      if (!(size > 0.0 && std::isfinite(size))) return false;
      X.col(c) /= size;
    }
  return true;
}

}  // namespace

namespace {

// The n x n upper triangle R leading T (R^T R = B^T B, B m x n): an upper bound on
// tr((R^T R)^-1) = ||R^-1||_F^2 = sum_i 1 / sigma_i^2, with the rounding of R^-1 (each of its
// columns solved backward stably, |dR| <= n eps |R|: a relative error within 4 n^2 eps
// kappa, kappa = ||R^-1||_F ||B||_F >= cond(R)); 0 where R is singular or too ill-conditioned
// for that bound to stay below 1e-3 (R^-1 into st.inv; bnorm = ||B||_F). st.trace_ratio
// becomes t rho for rho ~ sigma_min^2 (inf where there is no t): its gap clears rho only where
// t rho < 2.
double inverse_trace(const Mat& T, Eigen::Index n, double bnorm, double rho, ExtremesState& st) {
  st.trace_ratio = std::numeric_limits<double>::infinity();
  const double b = inverse_bound(T, n, st.inv);  // 1 / ||R^-1||_F
  if (!(b > 0.0) || !std::isfinite(b)) return 0.0;
  constexpr double eps = std::numeric_limits<double>::epsilon();
  const double eta = 4.0 * static_cast<double>(n * n) * eps * bnorm / b;
  if (!(eta <= 1e-3)) return 0.0;
  const double t = (1.0 + 2.0 * eta) / (b * b);
  st.trace_ratio = t * rho;
  return t;
}

// A lower bound on lambda_2(B^T B) from t >= tr((R^T R)^-1) (inverse_trace) and the Rayleigh
// quotient rho >= lambda_1: tr = sum_i 1 / lambda_i, so 1 / lambda_2 <= t - 1 / lambda_1 <=
// t - 1 / rho. R is the exact factor of a B + E, ||E||_F <= e = 8 m n eps ||B||_F (a QR's
// backward error), whose lambda_1 is at most (sqrt(rho) + e)^2 and whose sigma_{n-1} is
// within e of B's (Weyl): beta = (1 / sqrt(t - 1 / (sqrt(rho) + e)^2) - e)^2 (bnorm =
// ||B||_F). 0 where that gives nothing.
double trace_gap(double t, double rho, Eigen::Index m, Eigen::Index n, double bnorm) {
  constexpr double eps = std::numeric_limits<double>::epsilon();
  const double e = 8.0 * static_cast<double>(m * n) * eps * bnorm;
  const double top = std::sqrt(rho * (1.0 + 4.0 * static_cast<double>(m + n) * eps)) + e;  // >= sigma_1(B + E)
  const double rest = t - 1.0 / (top * top);  // >= 1 / lambda_2(B + E)
  if (!(rest > 0.0)) return 0.0;
  const double low = 1.0 / std::sqrt(rest) - e;  // <= sigma_{n-1}(B)
  return low > 0.0 ? low * low : 0.0;
}

}  // namespace

bool singular_extremes(const MatRef& B, const GramFactor& f, ExtremesState& st, double& sigma_min,
                       double& sigma_max) {
  const Eigen::Index m = B.rows(), n = B.cols();
  if (n == 1 && m >= 1) {  // sigma = ||B||, exactly: no bound to certify
    sigma_min = sigma_max = B.norm();
    return true;
  }
  if (n == 2 && m >= 2) {  // one Jacobi rotation makes two columns orthogonal: their norms
    st.Y = B;
    double alpha = st.Y.col(0).squaredNorm(), beta = st.Y.col(1).squaredNorm();
    const double gamma = st.Y.col(0).dot(st.Y.col(1));
    if (gamma != 0.0 && std::isfinite(gamma)) {
      double t, c, sn;
      jacobi_angle(alpha, beta, gamma, t, c, sn);
      rotate_columns(st.Y.col(0).data(), st.Y.col(1).data(), m, c, sn);
      alpha = st.Y.col(0).squaredNorm();
      beta = st.Y.col(1).squaredNorm();
    }
    sigma_min = std::sqrt(std::min(alpha, beta));
    sigma_max = std::sqrt(std::max(alpha, beta));
    return true;
  }
  const Eigen::Index sub = st.X.cols();
  constexpr double eps = std::numeric_limits<double>::epsilon();
  const bool factored = f.lu ? f.lu->matrix().rows() == n
                       : f.r ? f.r->rows() == n && f.r->cols() == n
                             : f.qr && f.qr->matrix().cols() == n && f.qr->matrix().rows() >= n;
  const Mat* tri = f.r ? f.r : f.qr ? &f.qr->matrix() : nullptr;  // an R with R^T R = B^T B
  if (n > 0 && m >= n && factored && st.rho > 0.0 && st.X.rows() == n && sub > 0) {
    const bool referenced = st.second > 0.0 && st.ref.rows() == m && st.ref.cols() == n;
    const double delta = referenced ? (B - st.ref).norm() : 0.0;  // >= ||B - B_0||_2
    const double low = referenced ? st.second - delta : 0.0;      // <= sigma_{n-1}(B) (Weyl)
    const double weyl = low > 0.0 ? low * low : 0.0;
    // B's column norms, once: the largest bounds sigma_max from below, their sum is ||B||_F^2
    double widest = 0.0, bsq = 0.0;
    for (Eigen::Index c = 0; c < n; ++c) {
      const double cn = B.col(c).squaredNorm();
      widest = std::max(widest, cn);
      bsq += cn;
    }
    const double bnorm = std::sqrt(bsq);
    // The trace bound's t (inverse_trace), made once a call where asked: at once where Weyl's
    // gap no longer clears the last sigma_min. Its gap 1 / (t - 1 / rho) clears rho only where
    // t rho < 2 (sigma_min^-2 more than the rest of the sum together): otherwise, as where
    // there is no R, the SVD at once.
    double traced = -1.0;
    if (!(weyl > st.rho) && tri) traced = inverse_trace(*tri, n, bnorm, st.rho, st);
    if (weyl > st.rho || (traced > 0.0 && st.trace_ratio < 1.9)) {
      const double slack = static_cast<double>(m + n) * eps * bsq;  // (g's rounding)
      st.Y.resize(m, sub);
      st.Xn.resize(n, sub);
      for (int pass = 0; pass < 3; ++pass) {
        // one step of subspace inverse iteration, then Rayleigh-Ritz: the k columns of X
        // converge to the k smallest right singular vectors, the smallest at the rate
        // (sigma_min / sigma_{n-k})^2 a pass
        gram_solve(f, st.X);
        if (!orthonormalize(st.X)) break;  // (a singular factor: inf or NaN)
        for (Eigen::Index c = 0; c < sub; ++c) st.Y.col(c).noalias() = B * st.X.col(c);
        Eigen::Index j = 0;
        if (sub > 1) {
          st.V.setIdentity(sub, sub);
          hestenes(st.Y, &st.V, st.d, st.svd);  // B X V = Y: orthogonal columns
          for (Eigen::Index c = 0; c < sub; ++c) st.Xn.col(c).noalias() = st.X * st.V.col(c);
          st.X.swap(st.Xn);
          st.d.minCoeff(&j);
        }
        const double rho = st.Y.col(j).squaredNorm() / st.X.col(j).squaredNorm();
        st.g.noalias() = B.transpose() * st.Y.col(j);
        st.g -= rho * st.X.col(j);
        const double g = st.g.norm() + slack;
        // Kato-Temple's interval within 1e-10 of rho, for a gap beta <= lambda_2 (beta > rho
        // fails for a NaN; n = 1 gives beta = inf and g = rounding)
        auto certifies = [&](double beta) { return beta > rho && rho > 0.0 && g * g <= 1e-10 * rho * (beta - rho); };
        double trace_beta = 0.0;
        // Weyl's gap narrow (below 2 rho), where a gap beta = 4 rho would do, or at the last
        // pass: the trace's, from R^-1 (O(n^3 / 6), against the SVD's sweeps), unless the last
        // trace made showed that it cannot clear rho (t rho >= 1.9)
        if (!certifies(weyl) && tri && st.trace_ratio < 1.9 &&
            ((weyl < 2.0 * rho && certifies(4.0 * rho)) || pass == 2)) {
          if (traced < 0.0) traced = inverse_trace(*tri, n, bnorm, rho, st);
          trace_beta = traced > 0.0 ? trace_gap(traced, rho, m, n, bnorm) : 0.0;
        }
        if (certifies(weyl) || certifies(trace_beta)) {
          st.rho = rho;
          sigma_min = std::sqrt(rho);
          double top = referenced ? st.top - delta : 0.0;  // <= sigma_max(B) (Weyl)
          top = std::max(top, std::sqrt(widest));  // (each column's norm <= sigma_max)
          if (st.u.size() == n && !(top >= 0.9 * st.top)) {  // (Weyl's bound fallen by 10 %:)
            // ||B u|| <= sigma_max for a unit u (to its rounding); then one power step
            // u <- B^T B u / ||.|| keeps u near the top right singular vector
            st.Bu.noalias() = B * st.u;
            top = std::max(top, st.Bu.norm() * (1.0 - 4.0 * static_cast<double>(m + n) * eps));
            st.u.noalias() = B.transpose() * st.Bu;
            const double un = st.u.norm();
            if (un > 0.0 && std::isfinite(un))
              st.u /= un;
            else
              st.u.resize(0);
          }
          sigma_max = top;
          if (trace_beta > weyl) {  // B the next reference: its bounds on sigma_{n-1} and sigma_max
            st.ref = B;
            st.second = std::sqrt(trace_beta);
            st.top = top;
          }
          return true;
        }
      }
    }
  }
  singular_values(B, &st.warm, st.svd, st.s);
  const Vec& s = st.s;
  const Eigen::Index k = s.size();
  sigma_min = k >= n && n > 0 ? s(n - 1) : 0.0;
  sigma_max = k ? s(0) : 0.0;
  // The next calls' reference. A computed singular value is within a few n eps sigma_max of
  // the exact one (the Jacobi sweeps' backward error): the bound on sigma_{n-1} keeps that off.
  st.second = 0.0;
  if (n > 0 && m >= n && k == n && s.allFinite()) {
    st.ref = B;
    st.top = s(0) * (1.0 - 64.0 * static_cast<double>(n) * eps);
    st.second = n >= 2 ? s(n - 2) - 64.0 * static_cast<double>(n) * eps * s(0)
                       : std::numeric_limits<double>::infinity();
    // the subspace: the k smallest, k the first (at most 3) that leaves the next singular value
    // above 3 sigma_min (the smallest then converges by 1/9 or better a pass)
    Eigen::Index sub = 1;
    while (sub < std::min<Eigen::Index>(n, kExtremesSubspace) && !(s(n - 1 - sub) > 3.0 * s(n - 1))) ++sub;
    st.X = st.warm.rightCols(sub);
    st.u = st.warm.col(0);
    st.trace_ratio = s(n - 1) > 0.0 ? s(n - 1) * s(n - 1) * s.cwiseAbs2().cwiseInverse().sum()  // (what a trace
                                    : std::numeric_limits<double>::infinity();               // bound would see)
    st.rho = s(n - 1) * s(n - 1);
  }
  return false;
}

namespace {

// 1 / ||R^-1||_F <= sigma_min(R) for the k x k upper triangle R that leads T, with R^-1 into
// Rinv; 0 where a pivot of R is zero.
double inverse_bound(const Mat& T, Eigen::Index k, Mat& Rinv) {
  for (Eigen::Index i = 0; i < k; ++i)
    if (T(i, i) == 0.0) return 0.0;
  // R^-1 is upper triangular: its columns [j0, j1) solve the leading j1 x j1 triangle only
  // (in blocks of 8 columns: about k^3 / 6 + k^2 operations, against k^3 / 2 for all of them)
  Rinv.setIdentity(k, k);
  constexpr Eigen::Index w = 8;
  for (Eigen::Index j0 = 0; j0 < k; j0 += w) {
    const Eigen::Index j1 = std::min(k, j0 + w);
    triangular_solve(T.data(), j1, T.outerStride(), Triangle::kUpper, Rinv.data() + j0 * k, j1 - j0, k);
  }
  return 1.0 / Rinv.norm();
}

// S <- the Q factor of S by Cholesky QR, given G = S^T S: S L^-T with G = L L^T, whose
// columns are orthonormal to about eps cond(G). Where tr(G) - n exceeds 1e4 (for the
// null-space bases [I; -Y] here, S^T S >= I, so that bounds cond(G)), a second pass on the
// result restores orthonormality to rounding (CholeskyQR2). False where a factorization
// fails.
bool cholesky_qr(Mat& S, Mat& G, Mat& L) {
  const bool second = G.trace() - static_cast<double>(S.cols()) > 1e4;
  if (!cholesky(G, 0.0, L)) return false;
  solve_right_lower_transposed(L, S);
  if (!second) return true;
  gram(S, G);
  if (!cholesky(G, 0.0, L)) return false;
  solve_right_lower_transposed(L, S);
  return true;
}

// The passive route of null_space_only (see its statement); false where it cannot decide.
bool passive_route(const MatRef& A, Eigen::Index N, double rtol, const PassiveSplit& split, NullSpaceWork& w,
                   NullSpace& out) {
  const std::vector<int>& active = *split.active;
  const std::vector<int>& passive = *split.passive;
  const Eigen::Index r = A.rows(), m = static_cast<Eigen::Index>(passive.size());
  const Eigen::Index n = static_cast<Eigen::Index>(active.size());
  if (m == 0 || r < m || n + m != N || w.residual_failed) return false;
  if (!(split.sigma_min > threshold(A.norm(), rtol))) return false;
  const Mat& Ap = *split.Ap;
  const bool factored = w.factored_of == &Ap;  // (by the margin, this step)
  w.factored_of = nullptr;
  w.X.resize(r, n);
  for (Eigen::Index j = 0; j < n; ++j) w.X.col(j) = A.col(active[static_cast<size_t>(j)]);
  if (r == m && split.blocks && split.blocks->size() > 1 && split.blocks->square()) {
    // A_p block diagonal up to a permutation (independent legs): an LU per block
    if (!factored) w.blu.compute(Ap, *split.blocks);
    w.Y.resize(m, n);
    w.blu.solve(w.X, w.Y, w.Yb);
  } else if (r == m) {
    w.blu.clear();
    if (!factored) w.lu.compute(Ap);
    w.Y = w.X;
    w.lu.solve_in_place(w.Y);
  } else {
    w.blu.clear();
    if (!factored) w.pqr.compute(Ap);
    w.pqr.apply_qt(w.X);
    if (!(w.X.bottomRows(r - m).norm() <= threshold(split.sigma_max, rtol))) {
      // rank(A) > m: redundant actuation, a property of the mechanism, so the next steps go
      // straight to the QR route (the routes agree: this saves the attempt, not a decision).
      w.residual_failed = true;
      return false;
    }
    w.Y = w.X.topRows(m);
    triangular_solve(w.pqr.matrix(), Triangle::kUpper, w.Y);
  }
  // Z: the Q factor of S = [I; -Y] (cholesky_qr), with S^T S = I + Y^T Y (cond(S^T S) <=
  // 1 + ||Y||_F^2: the second pass where A_p is nearly singular next to A_a)
  gram(w.Y, w.G);
  w.G.diagonal().array() += 1.0;
  w.S.resize(N, n);
  w.S.topRows(n).setIdentity();
  w.S.bottomRows(m) = -w.Y;
  if (!cholesky_qr(w.S, w.G, w.L)) return false;  // (only a non-finite A_a gets here)
  out.Z.resize(N, n);
  out.Z(indices(active), Eigen::all) = w.S.topRows(n);
  out.Z(indices(passive), Eigen::all) = w.S.bottomRows(m);
  out.rank = m;
  out.route = kRoutePassive;
  out.Apinv.resize(N, 0);
  w.passive = &passive;
  return true;
}

// Leg `b` of A (rows, cols: a block of A) by the elimination of its passive joints through
// the factorization of their block of A_p, made this step for its margin; false where the
// leg's passive joints are not one block of A_p so factored, or where the bound below does not
// certify the leg's full row rank against `upper` >= sigma_max(A).
//
// In the coordinates of that factorization A_b = [[R, T], [0, E]] (see LegElimination; the
// rotation by Q keeps the singular values). It has the right inverse
// X = [[R^-1, -Y0 E^+], [0, E^+]], so sigma_min(A_b) >= 1 / ||X||_2 >=
// 1 / (1 / sigma_min(R) + sqrt(1 + ||Y0||_F^2) / sigma_min(E)), with sigma_min(R) the block's
// margin (>= A_p's) and sigma_min(E) >= 1 / ||R_E^-1||_F.
bool eliminate_leg(const MatRef& A, const std::vector<int>& rows, const std::vector<int>& cols,
                   const PassiveSplit& split, double upper, double rtol, NullSpaceWork& w, LegElimination& leg) {
  leg.ap_block = -1;
  const ColumnBlocks& apb = *split.blocks;
  int blk = -1;
  size_t np = 0;
  leg.act.clear();
  for (int c : cols) {
    const int p = w.ap_of[static_cast<size_t>(c)];
    if (p < 0) {
      leg.act.push_back(c);
      continue;
    }
    const int pb = w.block_of[static_cast<size_t>(p)];
    if (blk >= 0 && pb != blk) return false;  // passive joints of two A_p blocks: the LQ of A_b
    blk = pb;
    ++np;
  }
  if (blk < 0 || np != apb.cols[static_cast<size_t>(blk)].size()) return false;
  const GramFactor& f = w.block_factors[static_cast<size_t>(blk)];
  if (!f.lu && !f.qr) return false;
  const std::vector<int>& prows = apb.rows[static_cast<size_t>(blk)];
  const auto mb = static_cast<Eigen::Index>(np), rp = static_cast<Eigen::Index>(prows.size());
  const auto na = static_cast<Eigen::Index>(leg.act.size());
  leg.extra.clear();  // (both row lists increase; the A_p block's rows are among the leg's)
  size_t j = 0;
  for (int i : rows) {
    if (j < prows.size() && prows[j] == i)
      ++j;
    else
      leg.extra.push_back(i);
  }
  if (j != prows.size() || rp < mb) return false;
  const auto ne = static_cast<Eigen::Index>(leg.extra.size());
  const Eigen::Index e = rp - mb + ne;
  if (e > na) return false;
  leg.pas.clear();
  for (int p : apb.cols[static_cast<size_t>(blk)]) leg.pas.push_back((*split.passive)[static_cast<size_t>(p)]);
  leg.X = A(indices(prows), indices(leg.act));
  if (f.qr) f.qr->apply_qt(leg.X);
  leg.Y0 = leg.X.topRows(mb);
  if (f.qr)
    triangular_solve(f.qr->matrix(), Triangle::kUpper, leg.Y0);
  else
    f.lu->solve_in_place(leg.Y0);
  double sigma_e = std::numeric_limits<double>::infinity();
  if (e > 0) {
    leg.E.resize(na, e);  // E^T
    leg.E.leftCols(rp - mb) = leg.X.bottomRows(rp - mb).transpose();
    leg.E.rightCols(ne) = A(indices(leg.extra), indices(leg.act)).transpose();
    leg.eqr.compute(leg.E);
    sigma_e = inverse_bound(leg.eqr.matrix(), e, leg.Ri);
  }
  const double lower = 1.0 / (1.0 / split.sigma_min + std::sqrt(1.0 + leg.Y0.squaredNorm()) / sigma_e);
  if (!(std::isfinite(lower) && lower > threshold(upper, rtol))) return false;
  // Z_b: the Q factor of S = [W; -Y0 W] (cholesky_qr; S^T S = I + (Y0 W)^T Y0 W >= I)
  const Eigen::Index d = na - e;
  leg.Zb.resize(na + mb, d);
  if (d > 0) {
    auto W = leg.Zb.topRows(na);
    W.setZero();
    W.bottomRows(d).setIdentity();
    if (e > 0) leg.eqr.apply_q(W);
    leg.Zb.bottomRows(mb).noalias() = -leg.Y0.lazyProduct(leg.Zb.topRows(na));  // (too small to pack for)
    gram(leg.Zb, leg.G);
    if (!cholesky_qr(leg.Zb, leg.G, leg.L)) return false;  // (only a non-finite A gets here)
  }
  leg.e = e;
  leg.ap_block = blk;
  return true;
}

// The QR route of null_space_impl block by block, for A's independent blocks (see
// null_space_only): each leg by the elimination of its passive joints (eliminate_leg) where
// `split` allows, else by the QR of A_b^T; false where a block is not certified to have full
// row rank.
bool qr_blocks_route(const MatRef& A, Eigen::Index N, double rtol, const ColumnBlocks& bl, const PassiveSplit& split,
                     NullSpaceWork& w, NullSpace& out) {
  const Eigen::Index r = A.rows();
  Eigen::Index covered = 0, d = 0;
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    if (rb > mb) return false;
    covered += rb;
    d += mb - rb;
  }
  if (covered != r) return false;  // a zero row: rank deficient, the SVD decides
  const double upper = A.norm();   // >= sigma_max(A), the largest of the blocks'
  w.qrs.resize(bl.size());
  w.Rinvs.resize(bl.size());
  w.legs.resize(bl.size());
  const bool eliminate = split.blocks && split.passive && w.factored_blocks == split.blocks &&
                         w.block_factors.size() == split.blocks->size() && split.sigma_min > 0.0;
  if (eliminate) {
    w.ap_of.assign(static_cast<size_t>(N), -1);
    for (size_t p = 0; p < split.passive->size(); ++p) w.ap_of[static_cast<size_t>((*split.passive)[p])] = static_cast<int>(p);
    w.block_of.assign(split.passive->size(), -1);
    for (size_t k = 0; k < split.blocks->size(); ++k)
      for (int p : split.blocks->cols[k]) w.block_of[static_cast<size_t>(p)] = static_cast<int>(k);
  }
  for (size_t b = 0; b < bl.size(); ++b) {
    w.legs[b].ap_block = -1;
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size());
    if (rb == 0) continue;
    if (eliminate && eliminate_leg(A, bl.rows[b], bl.cols[b], split, upper, rtol, w, w.legs[b])) continue;
    w.qrs[b].compute(A(indices(bl.rows[b]), indices(bl.cols[b])).transpose());
    const double lower = inverse_bound(w.qrs[b].matrix(), rb, w.Rinvs[b]);  // <= sigma_min(A_b)
    if (!(std::isfinite(lower) && lower > threshold(upper, rtol))) return false;
  }
  out.Z.setZero(N, d);
  w.Zb.resize(N, d);  // (each block's Z_b at its top left: one buffer, not one per size)
  Eigen::Index c = 0;
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    const LegElimination& leg = w.legs[b];
    if (leg.ap_block >= 0) {
      const auto na = static_cast<Eigen::Index>(leg.act.size());
      out.Z(indices(leg.act), Eigen::seqN(c, mb - rb)) = leg.Zb.topRows(na);
      out.Z(indices(leg.pas), Eigen::seqN(c, mb - rb)) = leg.Zb.bottomRows(leg.Zb.rows() - na);
    } else {
      auto Zb = w.Zb.topLeftCorner(mb, mb - rb);
      Zb.setZero();
      Zb.bottomRows(mb - rb).setIdentity();
      if (rb > 0) w.qrs[b].apply_q(Zb);  // Z_b = Q_b [0; I]
      out.Z(indices(bl.cols[b]), Eigen::seqN(c, mb - rb)) = Zb;
    }
    c += mb - rb;
  }
  out.rank = r;
  out.route = kRouteQrBlocks;
  out.Apinv.resize(N, 0);
  w.qr_blocks = &bl;
  return true;
}

// inv = 1 / l with l = 1 / ||R^-1||_F <= sigma_min(B) for B (k x n, k <= n) by B^T = Q R
// (into qr, R^-1 into Rinv); inv = 0 for k = 0; false where a pivot of R vanishes or B is
// not finite.
bool inverse_row_bound(const Mat& B, SmallQR& qr, Mat& Rinv, double& inv) {
  inv = 0.0;
  if (B.rows() == 0) return true;
  qr.compute(B.transpose());
  const double lower = inverse_bound(qr.matrix(), B.rows(), Rinv);
  if (!(std::isfinite(lower) && lower > 0.0)) return false;
  inv = 1.0 / lower;
  return true;
}

// The route through the hub H (see null_space_only); false where H is not a set of A's
// columns, where a row of A lies in H alone, or where the bound below does not certify A's
// full row rank.
//
// A leg's block A_b (r_b x n_b) of A_B is wide (r_b <= n_b: A_b^T = Q_b R_b, Z_b = Q_b [0; I])
// or tall (r_b > n_b: A_b = Q_b [R_b; 0], its rows rotated by Q_b^T into [T_b, R_b] and
// [C_b, 0]). The tall legs' rows C x_H = 0 (C = [C_b], c x h) constrain the hub itself:
// C^T = Q_C R_C, N_H = Q_C [0; I]. Then null(A) is spanned by
// S = [[N_H, 0], [Y N_H, Z_B]] with Y_b = -A_b^+ A_Hb (wide) or -R_b^-1 T_b (tall), and
// S^T S >= I. With l_B <= sigma_min of every A_b and l_C <= sigma_min(C) (1 / ||R^-1||_F),
// A has the right inverse [[0, C^+], [A_R^+, -A_R^+ A_H C^+]] in those rows' coordinates, so
// sigma_min(A) >= 1 / (1 / l_C + 1 / l_B + ||A_H||_F / (l_B l_C)) (1 / l_C = 0 for c = 0).
bool hub_route(const MatRef& A, Eigen::Index N, double rtol, const std::vector<int>& hub, NullSpaceWork& w,
               NullSpace& out) {
  const Eigen::Index r = A.rows(), h = static_cast<Eigen::Index>(hub.size());
  if (h == 0 || h >= N || r == 0) return false;
  if (w.hub_key != hub || static_cast<Eigen::Index>(w.hub_rest.size() + hub.size()) != N) {  // B: outside H
    w.hub_key.clear();
    if (!complement(hub, N, w.hub_rest)) return false;
    w.hub_key = hub;
  }
  const std::vector<int>& rest = w.hub_rest;
  const auto nb = static_cast<Eigen::Index>(rest.size());
  w.AB.resize(r, nb);
  for (Eigen::Index j = 0; j < nb; ++j) w.AB.col(j) = A.col(rest[static_cast<size_t>(j)]);
  ColumnBlocks& bl = w.hub_blocks;
  bl.update(w.AB);
  Eigen::Index covered = 0, c = 0, dz = 0;
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    covered += rb;
    if (rb > mb)
      c += rb - mb;
    else
      dz += mb - rb;
  }
  if (covered != r || c > h) return false;  // a row in H alone, or more hub rows than hub columns
  const size_t k = bl.size();
  w.hub_qrs.resize(k);
  w.hub_Rinvs.resize(k);
  w.hub_cols.resize(k);
  w.hub_T.resize(k);
  w.hub_C.resize(c, h);
  double inv_b = 0.0;  // 1 / l_B
  Eigen::Index ci = 0;
  for (size_t b = 0; b < k; ++b) {
    std::vector<int>& cols = w.hub_cols[b];
    cols.clear();
    for (int j : bl.cols[b]) cols.push_back(rest[static_cast<size_t>(j)]);
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    if (rb == 0) continue;
    const auto Ab = w.AB(indices(bl.rows[b]), indices(bl.cols[b]));
    double lower;
    w.hub_T[b] = A(indices(bl.rows[b]), indices(hub));  // A_Hb
    if (rb <= mb) {
      w.hub_qrs[b].compute(Ab.transpose());
      lower = inverse_bound(w.hub_qrs[b].matrix(), rb, w.hub_Rinvs[b]);
    } else {
      w.hub_qrs[b].compute(Ab);
      lower = inverse_bound(w.hub_qrs[b].matrix(), mb, w.hub_Rinvs[b]);
      w.hub_qrs[b].apply_qt(w.hub_T[b]);  // [T_b; C_b]
      w.hub_C.middleRows(ci, rb - mb) = w.hub_T[b].bottomRows(rb - mb);
      ci += rb - mb;
    }
    if (!(std::isfinite(lower) && lower > 0.0)) return false;
    inv_b = std::max(inv_b, 1.0 / lower);
  }
  double inv_c = 0.0;  // 1 / l_C
  if (!inverse_row_bound(w.hub_C, w.hub_cqr, w.hub_cRinv, inv_c)) return false;
  const double bound = 1.0 / (inv_c + inv_b + A(Eigen::all, indices(hub)).norm() * inv_b * inv_c);
  if (!(bound > threshold(A.norm(), rtol))) return false;
  // N_H (h x (h - c)) and S, leg by leg
  const Eigen::Index dh = h - c, d = dh + dz;
  w.hub_N.setZero(h, dh);
  w.hub_N.bottomRows(dh).setIdentity();
  if (c > 0) w.hub_cqr.apply_q(w.hub_N);
  w.S.setZero(N, d);
  w.S(indices(hub), Eigen::seqN(0, dh)) = w.hub_N;
  Eigen::Index col = dh;
  for (size_t b = 0; b < k; ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    const std::vector<int>& cols = w.hub_cols[b];
    if (rb > mb) {  // Y_b N_H = -R_b^-1 T_b N_H
      auto Hb = scratch(w.Hb, mb, dh);
      Hb.noalias() = w.hub_T[b].topRows(mb) * w.hub_N;
      auto Zb = scratch(w.Zb, mb, dh);
      Zb.noalias() = -(w.hub_Rinvs[b] * Hb);
      w.S(indices(cols), Eigen::seqN(0, dh)) = Zb;
      continue;
    }
    const Eigen::Index db = mb - rb;
    auto Zb = scratch(w.Zb, mb, dh + db);
    Zb.setZero();
    Zb.bottomRightCorner(db, db).setIdentity();
    if (rb > 0) {  // Q_b [[-R_b^-T A_Hb N_H, 0], [0, I]]
      auto Hb = scratch(w.Hb, rb, dh);
      Hb.noalias() = w.hub_T[b] * w.hub_N;
      Zb.topLeftCorner(rb, dh).noalias() = -(w.hub_Rinvs[b].transpose() * Hb);
      w.hub_qrs[b].apply_q(Zb);
    }
    w.S(indices(cols), Eigen::seqN(0, dh)) = Zb.leftCols(dh);
    if (db > 0) w.S(indices(cols), Eigen::seqN(col, db)) = Zb.rightCols(db);
    col += db;
  }
  gram(w.S, w.G);
  if (!cholesky_qr(w.S, w.G, w.L)) return false;  // (only a non-finite A gets here)
  out.Z = w.S;
  out.rank = r;
  out.route = kRouteHub;
  out.Apinv.resize(N, 0);
  return true;
}

// Each leg's passive joints' rows of out from its rows K of a solution, Y (|K| x c):
// X_b = R_b^-1 (V_b - F_b Y), V_b the top rows of the leg's Q_b^T B (w.Vbs, `with_v`) or zero
// (null(A): B = 0), F_b Y over the leg's columns of K (hub_elimination).
template <class YBlock>
void eliminated_legs(NullSpaceWork& w, const HubQR& hq, const YBlock& Y, bool with_v, Mat& out) {
  const Eigen::Index c = Y.cols();
  for (size_t b = 0; b < hq.legs(); ++b) {
    const auto pb = static_cast<Eigen::Index>(w.elim_cols[b].size());
    const std::vector<int>& kc = w.elim_kcols[b];
    auto Yk = scratch(w.Xj, static_cast<Eigen::Index>(kc.size()), c);
    Yk = Y(indices(kc), Eigen::all);
    auto Xb = scratch(w.Wb, pb, c);
    if (with_v)
      Xb = w.Vbs[b].topLeftCorner(pb, c);
    else
      Xb.setZero();
    Xb.noalias() -= w.elim_top[b].lazyProduct(Yk);
    triangular_solve(hq.leg_qr(b).matrix(), Triangle::kUpper, Xb);
    out(indices(w.elim_cols[b]), Eigen::all) = Xb;
  }
}

// The route through the hub with each leg's passive joints eliminated by A_p's HubQR, made
// this step for the margin (see null_space_only); false where there is none, where its legs
// and hub do not cover A's passive columns, or where the bound below does not certify A's
// full row rank.
//
// Leg b's rows rotated by its Q_b^T are [R_b, F_b, T_b] on (its passive joints, K) and
// [0, A_K'b] (every other passive joint is zero in a leg's rows), K the motors and then H;
// the rows on H alone join A_K' as they are. So x is in null(A) where x_K is in null(A_K')
// and each leg's x_b = -R_b^-1 [F_b, T_b] x_K: null(A) is spanned by
// S = [[Z_K'], [-R_P^-1 F Z_K']] (rows K, then the legs' passive joints), S^T S >= I, Z
// its Q factor. In those coordinates A = [[R_P, F], [0, A_K']] has the right inverse
// [[R_P^-1, -R_P^-1 F A_K'^+], [0, A_K'^+]], so with l_R <= sigma_min(R_P) (R_P = diag(R_b):
// leading columns of HubQR's R, sigma_min(A_p) bounds it) and l_K <= sigma_min(A_K')
// (1 / ||R_K^-1||_F from A_K'^T = Q_K R_K), sigma_min(A) >= 1 / (1 / l_R +
// sqrt(1 + ||F||_F^2 / l_R^2) / l_K). A QR of the small A_K'^T (motors and hub: 18 x 12 for
// a 12-motor biped) and the rotation of the motors' columns in place of the QR of every
// leg's whole A_b^T.
bool hub_elimination(const MatRef& A, Eigen::Index N, double rtol, const PassiveSplit& split, NullSpaceWork& w,
                     NullSpace& out) {
  const HubQR& hq = *split.hub_qr;
  const std::vector<int>& active = *split.active;
  const std::vector<int>& passive = *split.passive;
  const std::vector<int>& hub = *split.hub;
  if (!hq.valid() || !(split.sigma_min > 0.0) || !std::isfinite(split.sigma_min)) return false;
  const Eigen::Index r = A.rows();
  const auto n = static_cast<Eigen::Index>(active.size()), h = static_cast<Eigen::Index>(hub.size());
  const size_t k = hq.legs();
  w.elim_keep.assign(active.begin(), active.end());
  w.elim_keep.insert(w.elim_keep.end(), hub.begin(), hub.end());
  const Eigen::Index nk = n + h;
  w.elim_cols.resize(k);
  w.elim_kcols.resize(k);
  w.elim_top.resize(k);
  Eigen::Index p = 0, rr = static_cast<Eigen::Index>(hq.hub_rows().size());
  for (size_t b = 0; b < k; ++b) {
    std::vector<int>& cols = w.elim_cols[b];
    cols.clear();
    for (int j : hq.leg_columns(b)) {
      if (j < 0 || j >= static_cast<int>(passive.size())) return false;
      cols.push_back(passive[static_cast<size_t>(j)]);
    }
    p += static_cast<Eigen::Index>(cols.size());
    rr += static_cast<Eigen::Index>(hq.leg_rows(b).size() - cols.size());
    if (hq.leg_hub(b).cols() != h) return false;
  }
  if (p + nk != N || p + rr != r || rr > nk) return false;  // (not A's split, or more rows than K's columns)
  w.elim_red.setZero(rr, nk);
  double top = 0.0;  // ||F||_F^2
  Eigen::Index ri = 0;
  for (size_t b = 0; b < k; ++b) {
    const std::vector<int>& rows = hq.leg_rows(b);
    const auto rb = static_cast<Eigen::Index>(rows.size()), pb = static_cast<Eigen::Index>(w.elim_cols[b].size());
    std::vector<int>& kc = w.elim_kcols[b];  // the motors with an entry in the leg's rows, then H
    kc.clear();
    for (Eigen::Index j = 0; j < n; ++j)
      if ((A(indices(rows), active[static_cast<size_t>(j)]).array() != 0.0).any()) kc.push_back(static_cast<int>(j));
    const auto na = static_cast<Eigen::Index>(kc.size());
    for (Eigen::Index j = 0; j < h; ++j) kc.push_back(static_cast<int>(n + j));
    auto G = scratch(w.elim_G, rb, na + h);  // Q_b^T A on those columns (H's rotated by HubQR)
    for (Eigen::Index j = 0; j < na; ++j) G.col(j) = A(indices(rows), active[static_cast<size_t>(kc[static_cast<size_t>(j)])]);
    auto Ga = G.leftCols(na);
    hq.leg_qr(b).apply_qt(Ga);
    G.rightCols(h) = hq.leg_hub(b);
    w.elim_top[b] = G.topRows(pb);
    top += w.elim_top[b].squaredNorm();
    w.elim_red(Eigen::seqN(ri, rb - pb), indices(kc)) = G.bottomRows(rb - pb);
    ri += rb - pb;
  }
  for (int i : hq.hub_rows()) w.elim_red.row(ri++) = A(i, indices(w.elim_keep));
  double inv_k = 0.0;  // 1 / l_K
  if (!inverse_row_bound(w.elim_red, w.elim_qr_red, w.elim_Rinv, inv_k)) return false;
  const double lr = split.sigma_min;
  const double bound = 1.0 / (1.0 / lr + std::sqrt(1.0 + top / (lr * lr)) * inv_k);
  if (!(bound > threshold(A.norm(), rtol))) return false;
  const Eigen::Index d = nk - rr;
  auto ZK = scratch(w.Zb, nk, d);  // Z_K' = Q_K [0; I]
  ZK.setZero();
  ZK.bottomRows(d).setIdentity();
  if (rr > 0) w.elim_qr_red.apply_q(ZK);
  w.S.resize(N, d);
  w.S(indices(w.elim_keep), Eigen::all) = ZK;
  eliminated_legs(w, hq, ZK, false, w.S);
  gram(w.S, w.G);
  if (!cholesky_qr(w.S, w.G, w.L)) return false;  // (only a non-finite A gets here)
  w.hub_elim = true;
  w.elim_hub = &hq;
  out.Z = w.S;
  out.rank = r;
  out.route = kRouteHub;
  out.Apinv.resize(N, 0);
  return true;
}

void null_space_impl(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& w, NullSpace& out, bool pinv,
                     const PassiveSplit* split) {
  const Eigen::Index r = A.rows();
  out.route = kRouteSvd;
  w.hub_elim = false;
  if (split && r > 0 && passive_route(A, N, rtol, *split, w, out)) return;
  if (split && r > 0 && split->a_blocks) {
    split->a_blocks->update(A);
    if (split->a_blocks->size() > 1 && qr_blocks_route(A, N, rtol, *split->a_blocks, *split, w, out)) return;
  }
  if (split && split->hub && split->hub_qr && hub_elimination(A, N, rtol, *split, w, out)) return;
  if (split && split->hub && hub_route(A, N, rtol, *split->hub, w, out)) return;
  if (r == 0) {
    out.Z.setIdentity(N, N);
    out.Apinv.resize(N, 0);
    out.rank = 0;
    return;
  }
  if (r <= N) {
    w.qr.compute(A.transpose());
    w.R = w.qr.matrix().topRows(r).triangularView<Eigen::Upper>();
    const double upper = w.R.norm();
    const double lower = inverse_bound(w.R, r, w.Rinv);  // <= sigma_min(A)
    if (std::isfinite(lower) && lower > threshold(upper, rtol)) {  // ||R||_F >= sigma_max(A)
      out.rank = r;
      out.route = kRouteQr;
      if (pinv) {
        w.Q.setIdentity(N, N);
        w.qr.apply_q(w.Q);
        out.Z = w.Q.rightCols(N - r);
        out.Apinv.noalias() = w.Q.leftCols(r) * w.Rinv.transpose();  // A^+ = Q_1 R^-T
      } else {
        // Z = Q [0; I]: the reflectors applied to the last N - r columns of the identity only.
        out.Z.setZero(N, N - r);
        out.Z.bottomRows(N - r).setIdentity();
        w.qr.apply_q(out.Z);
        out.Apinv.resize(N, 0);
      }
      return;
    }
  }
  // Rank deficient or nearly so, or more rows than columns: the SVD decides. A^T = U S V^T.
  Mat U, V;
  Vec s;
  svd(A.transpose(), true, U, s, V, nullptr, w.svd);
  out.rank = count_rank(s, rtol);
  const Mat Ur = U.leftCols(out.rank);
  out.Z = complement(Ur);
  out.Apinv = Ur * s.head(out.rank).cwiseInverse().asDiagonal() * V.leftCols(out.rank).transpose();
}

}  // namespace

void null_space(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& w, NullSpace& out) {
  null_space_impl(A, N, rtol, w, out, true, nullptr);
}

void null_space_only(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& w, NullSpace& out,
                     const PassiveSplit* split) {
  null_space_impl(A, N, rtol, w, out, false, split);
}

namespace {

// A_b^+ b(rows of leg) into out's entries on the leg's columns, for a leg eliminated by
// eliminate_leg: x0 = [x_a; x_p] with x_a = E^+ c_E = Q_E [R_E^-T c_E; 0] and
// x_p = R^-1 c_R - Y0 x_a (c = the leg's part of b in the factorization's coordinates: c_R its
// first m_b entries, c_E the rest and then the rows with no passive entry) solves A_b x0 = b_b;
// then (I - Z_b Z_b^T) x0, the solution of least norm.
void eliminated_pinv_times(NullSpaceWork& w, const LegElimination& leg, const VecRef& b, Vec& out) {
  const GramFactor& f = w.block_factors[static_cast<size_t>(leg.ap_block)];
  const std::vector<int>& prows = w.factored_blocks->rows[static_cast<size_t>(leg.ap_block)];
  const auto rp = static_cast<Eigen::Index>(prows.size()), mb = static_cast<Eigen::Index>(leg.pas.size());
  const auto na = static_cast<Eigen::Index>(leg.act.size()), ne = static_cast<Eigen::Index>(leg.extra.size());
  auto cb = w.vb.head(rp);
  cb = b(indices(prows));
  if (f.qr) f.qr->apply_qt(cb);
  auto xa = w.xa.head(na);
  xa.setZero();
  if (leg.e > 0) {
    auto z = xa.head(leg.e);
    z.head(rp - mb) = cb.tail(rp - mb);
    z.tail(ne) = b(indices(leg.extra));
    triangular_solve(leg.eqr.matrix(), Triangle::kUpperTransposed, z);
    leg.eqr.apply_q(xa);
  }
  auto xp = w.wb.head(mb);
  xp = cb.head(mb);
  if (f.qr)
    triangular_solve(f.qr->matrix(), Triangle::kUpper, xp);
  else
    f.lu->solve_in_place(xp);
  xp.noalias() -= leg.Y0 * xa;
  auto t = w.ta.head(leg.Zb.cols());
  t.noalias() = leg.Zb.topRows(na).transpose() * xa;
  t.noalias() += leg.Zb.bottomRows(mb).transpose() * xp;
  xa.noalias() -= leg.Zb.topRows(na) * t;
  xp.noalias() -= leg.Zb.bottomRows(mb) * t;
  out(indices(leg.act)) = xa;
  out(indices(leg.pas)) = xp;
}

}  // namespace

namespace {

// out = A^+ B on the route through the hub by elimination (hub_elimination): X0 solves
// A X0 = B with X0_K = A_K'^+ B' (B' = each leg's bottom rows of Q_b^T B_b, then the rows on H
// alone; A_K'^+ = Q_K [R_K^-T; 0]) and each leg's X0_b = R_b^-1 (top rows of Q_b^T B_b - F_b X0_K);
// the caller (hub_pinv) then projects.
void eliminated_hub_pinv(NullSpaceWork& w, const NullSpace& ns, const Mat& B, Mat& out) {
  const HubQR& hq = *w.elim_hub;
  const Eigen::Index kc = B.cols(), nk = static_cast<Eigen::Index>(w.elim_keep.size()), rr = w.elim_red.rows();
  const size_t legs = hq.legs();
  out.setZero(ns.Z.rows(), kc);
  auto Br = scratch(w.Gam, rr, kc);
  w.Vbs.resize(legs);
  Eigen::Index ri = 0;
  for (size_t b = 0; b < legs; ++b) {
    const std::vector<int>& rows = hq.leg_rows(b);
    const auto rb = static_cast<Eigen::Index>(rows.size()), pb = static_cast<Eigen::Index>(w.elim_cols[b].size());
    auto Vb = scratch(w.Vbs[b], rb, kc);  // (a buffer that only grows: a step calls this with 1 and with k columns)
    Vb = B(indices(rows), Eigen::all);
    for (Eigen::Index j = 0; j < kc; ++j) {  // (a column with no entry in the leg's rows stays zero)
      auto v = Vb.col(j);
      if ((v.array() != 0.0).any()) hq.leg_qr(b).apply_qt(v);
    }
    Br.middleRows(ri, rb - pb) = Vb.bottomRows(rb - pb);
    ri += rb - pb;
  }
  for (int i : hq.hub_rows()) Br.row(ri++) = B.row(i);
  auto Y = scratch(w.Xh, nk, kc);
  Y.setZero();
  if (rr > 0) {
    Y.topRows(rr).noalias() = w.elim_Rinv.transpose().lazyProduct(Br);
    w.elim_qr_red.apply_q(Y);
  }
  out(indices(w.elim_keep), Eigen::all) = Y;
  eliminated_legs(w, hq, Y, true, out);
}

// A solution X0 of A X0 = B (N x k) on the route through the hub (hub_pinv projects it):
// X_H = C^+ Gamma from the tall legs' rotated rows Q_b^T B_b = [Gamma_T; Gamma_C]; then each leg's X_b = A_b^+ (B_b - A_Hb X_H) (wide) or R_b^-1 (Gamma_T - T_b X_H) (tall), on
// the columns that reach it (B_b or X_H not zero there: a contact's unit vector reaches its
// own leg alone where no leg is tall).
void routed_hub_pinv(NullSpaceWork& w, const NullSpace& ns, const Mat& B, Mat& out) {
  const ColumnBlocks& bl = w.hub_blocks;
  const std::vector<int>& hub = w.hub_key;
  const auto h = static_cast<Eigen::Index>(hub.size()), c = w.hub_C.rows(), k = B.cols();
  out.setZero(ns.Z.rows(), k);
  auto Xh = scratch(w.Xh, h, k);  // (blocks of buffers that only grow: k is 1 or a contact count)
  Xh.setZero();
  if (c > 0) {
    auto Gam = scratch(w.Gam, c, k);
    Eigen::Index ci = 0;
    for (size_t b = 0; b < bl.size(); ++b) {
      const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
      if (rb <= mb) continue;
      auto Vb = scratch(w.Vb, rb, k);
      Vb = B(indices(bl.rows[b]), Eigen::all);
      w.hub_qrs[b].apply_qt(Vb);
      Gam.middleRows(ci, rb - mb) = Vb.bottomRows(rb - mb);
      ci += rb - mb;
    }
    Xh.topRows(c).noalias() = w.hub_cRinv.transpose() * Gam;
    w.hub_cqr.apply_q(Xh);
    out(indices(hub), Eigen::all) = Xh;
  }
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    if (rb == 0) continue;
    w.jb.clear();
    for (Eigen::Index j = 0; j < k; ++j)
      if ((B(indices(bl.rows[b]), j).array() != 0.0).any() || (Xh.col(j).array() != 0.0).any())
        w.jb.push_back(static_cast<int>(j));
    if (w.jb.empty()) continue;
    const auto kb = static_cast<Eigen::Index>(w.jb.size());
    auto Vb = scratch(w.Vb, rb, kb);
    auto Xj = scratch(w.Xj, h, kb);
    for (Eigen::Index i = 0; i < kb; ++i) {
      const auto j = static_cast<Eigen::Index>(w.jb[static_cast<size_t>(i)]);
      Vb.col(i) = B(indices(bl.rows[b]), j);
      Xj.col(i) = Xh.col(j);
    }
    auto Wb = scratch(w.Wb, mb, kb);
    if (rb <= mb) {
      if (c > 0) Vb.noalias() -= w.hub_T[b] * Xj;
      Wb.setZero();
      Wb.topRows(rb).noalias() = w.hub_Rinvs[b].transpose() * Vb;
      w.hub_qrs[b].apply_q(Wb);
      out(indices(w.hub_cols[b]), indices(w.jb)) = Wb;
    } else {
      w.hub_qrs[b].apply_qt(Vb);
      Wb = Vb.topRows(mb);
      Wb.noalias() -= w.hub_T[b].topRows(mb) * Xj;
      auto Ub = scratch(w.Ub, mb, kb);
      Ub.noalias() = w.hub_Rinvs[b] * Wb;
      out(indices(w.hub_cols[b]), indices(w.jb)) = Ub;
    }
  }
}

// out = A^+ B (N x k) on the route through the hub: (I - Z Z^T) X0 for a solution X0 of
// A X0 = B, from the elimination through A_p's HubQR or from the legs' own QRs, as the null
// space was made; without `project`, X0 itself.
void hub_pinv(NullSpaceWork& w, const NullSpace& ns, const Mat& B, Mat& out, bool project = true) {
  const Eigen::Index k = B.cols();
  if (w.hub_elim)
    eliminated_hub_pinv(w, ns, B, out);
  else
    routed_hub_pinv(w, ns, B, out);
  if (!project) return;
  auto Pz = scratch(w.Pz, ns.Z.cols(), k);
  Pz.noalias() = ns.Z.transpose() * out;
  out.noalias() -= ns.Z * Pz;
}

}  // namespace

void pinv_times(NullSpaceWork& w, const NullSpace& ns, const VecRef& b, Vec& out) {
  if (ns.route == kRoutePassive) {
    const std::vector<int>& passive = *w.passive;
    const Eigen::Index m = static_cast<Eigen::Index>(passive.size()), N = ns.Z.rows();
    if (b.size() == m && w.blu.active()) {
      w.xp.resize(m);
      w.blu.solve(b, w.xp, w.wb);
    } else if (b.size() == m) {
      w.xp = b;
      w.lu.solve_in_place(w.xp);
    } else {
      w.xq = b;
      w.pqr.apply_qt(w.xq);
      w.xp = w.xq.head(m);
      triangular_solve(w.pqr.matrix(), Triangle::kUpper, w.xp);
    }
    out.setZero(N);
    out(indices(passive)) = w.xp;
    w.t.noalias() = ns.Z.transpose() * out;
    out.noalias() -= ns.Z * w.t;
    return;
  }
  if (ns.route == kRouteHub) {
    w.Bv = b;  // (its own buffers: pinv_columns' have another shape)
    hub_pinv(w, ns, w.Bv, w.Xo);
    out = w.Xo.col(0);
    return;
  }
  if (ns.route == kRouteQrBlocks) {  // A^+ b block by block: Q_b [R_b^-T b_b; 0]
    const ColumnBlocks& bl = *w.qr_blocks;
    out.setZero(ns.Z.rows());
    w.vb.resize(b.size());  // (each block's part at the heads: one buffer each, not one per size)
    w.wb.resize(ns.Z.rows());
    w.xa.resize(ns.Z.rows());
    w.ta.resize(ns.Z.rows());
    for (size_t k = 0; k < bl.size(); ++k) {
      const auto rb = static_cast<Eigen::Index>(bl.rows[k].size()), mb = static_cast<Eigen::Index>(bl.cols[k].size());
      if (rb == 0) continue;
      if (w.legs[k].ap_block >= 0) {
        eliminated_pinv_times(w, w.legs[k], b, out);
        continue;
      }
      auto vb = w.vb.head(rb);
      auto wb = w.wb.head(mb);
      vb = b(indices(bl.rows[k]));
      wb.setZero();
      wb.head(rb).noalias() = w.Rinvs[k].transpose() * vb;
      w.qrs[k].apply_q(wb);
      out(indices(bl.cols[k])) = wb;
    }
    return;
  }
  if (ns.route != kRouteQr || ns.Apinv.cols() == b.size()) {
    out.noalias() = ns.Apinv * b;
    return;
  }
  const Eigen::Index r = ns.rank, N = ns.Z.rows();
  out.setZero(N);
  out.head(r).noalias() = w.Rinv.transpose() * b;  // A^+ b = Q_1 R^-T b = Q [R^-T b; 0]
  w.qr.apply_q(out);
}

void pinv_columns(NullSpaceWork& w, const NullSpace& ns, Eigen::Index r, const std::vector<int>& rows, Mat& out,
                  bool particular) {
  const Eigen::Index N = ns.Z.rows(), k = static_cast<Eigen::Index>(rows.size());
  out.resize(N, k);
  if (ns.route != kRouteHub) {  // column by column
    w.e.setZero(r);
    for (Eigen::Index j = 0; j < k; ++j) {
      w.e(rows[static_cast<size_t>(j)]) = 1.0;
      pinv_times(w, ns, w.e, w.ecol);
      out.col(j) = w.ecol;
      w.e(rows[static_cast<size_t>(j)]) = 0.0;
    }
    return;
  }
  w.Bh.setZero(r, k);  // the unit vectors, at once
  for (Eigen::Index j = 0; j < k; ++j) w.Bh(rows[static_cast<size_t>(j)], j) = 1.0;
  hub_pinv(w, ns, w.Bh, out, !particular);
}

NullSpace null_space(const MatRef& A, Eigen::Index N, double rtol) {
  NullSpaceWork work;
  NullSpace out;
  null_space(A, N, rtol, work, out);
  return out;
}


void triangular_solve(const double* T, Eigen::Index n, Eigen::Index ldt, Triangle which, double* B, Eigen::Index k,
                      Eigen::Index ldb) {
  if (n > 0 && k > 0) substitute(T, n, ldt, static_cast<int>(which), B, k, ldb);
}

void solve_right_lower_transposed(const Mat& L, Mat& X) {
  if (X.size() > 0) right_substitute(L.data(), L.rows(), X.data(), X.rows());
}


void SmallQR::factor() {
  tau_.resize(qr_.cols());
  qr_factor(qr_.data(), qr_.rows(), qr_.cols(), tau_.data());
}

void SmallLU::factor() {
  piv_.resize(static_cast<size_t>(lu_.rows()));
  lu_factor(lu_.data(), lu_.rows(), piv_.data());
}

// (A plain loop: faster than Eigen's LLT below about 20 x 20, the sizes of a control step.)
bool cholesky(const Mat& S, double rel, Mat& L) {
  L = S.triangularView<Eigen::Lower>();
  return cholesky_factor(L.data(), L.rows(), rel * (S.rows() ? S.diagonal().maxCoeff() : 0.0));
}


// (Eigen's products: the hand-written tiles they replaced gained 1.00-1.07x on the whole
// update, docs/performance.md)
void gram(const MatRef& B, Mat& G) {
  G.resize(B.cols(), B.cols());
  G.noalias() = B.transpose() * B;
}

namespace {

// Whether o_ij b_ij is zero everywhere over the r x m column-major o (leading dimension r) and b
// (leading dimension ldb): b vanishes wherever o does not (a NaN or an inf in b counts as not
// zero). The products' bits, sign cleared, are or-ed together: no chain of additions sets the
// pace, as a sum's did (a tenth of a two-legged robot's step). Compiled like jacobi_sweeps.
PROJCTL_CLONES
bool outside_zero(const double* o, const double* b, Eigen::Index r, Eigen::Index m, Eigen::Index ldb) {
  std::uint64_t bits = 0;
  // (contiguous columns make one run: the reduction's tail once, not once a column)
  const Eigen::Index runs = ldb == r ? 1 : m, len = ldb == r ? r * m : r;
  for (Eigen::Index j = 0; j < runs; ++j) {
    const double* oj = o + j * r;
    const double* bj = b + j * ldb;
#pragma omp simd reduction(| : bits)
    for (Eigen::Index i = 0; i < len; ++i) {
      const double p = oj[i] * bj[i];
      std::uint64_t u;
      std::memcpy(&u, &p, sizeof u);
      bits |= u & 0x7fffffffffffffffULL;
    }
  }
  return bits == 0;
}

int find_root(std::vector<int>& parent, int j) {
  while (parent[static_cast<size_t>(j)] != j) {
    parent[static_cast<size_t>(j)] = parent[static_cast<size_t>(parent[static_cast<size_t>(j)])];  // path halving
    j = parent[static_cast<size_t>(j)];
  }
  return j;
}

}  // namespace

bool ColumnBlocks::update(const MatRef& B) {
  const Eigen::Index r = B.rows(), m = B.cols();
  if (outside.rows() == r && outside.cols() == m &&
      (cols.size() <= 1 || outside_zero(outside.data(), B.data(), r, m, B.outerStride())))
    return false;
  // Union-find over the columns: a row's nonzeros join their columns into one block.
  const int mi = static_cast<int>(m);
  parent.resize(static_cast<size_t>(m));
  for (int j = 0; j < mi; ++j) parent[static_cast<size_t>(j)] = j;
  for (Eigen::Index i = 0; i < r; ++i) {
    int first = -1;
    for (int j = 0; j < mi; ++j) {
      if (B(i, j) == 0.0) continue;
      const int root = find_root(parent, j);
      if (first < 0)
        first = root;
      else if (root != first)
        parent[static_cast<size_t>(root)] = first;
    }
  }
  std::vector<int> label(static_cast<size_t>(m), -1);
  int blocks = 0;
  for (int j = 0; j < mi; ++j) {
    const int root = find_root(parent, j);
    if (label[static_cast<size_t>(root)] < 0) label[static_cast<size_t>(root)] = blocks++;
    label[static_cast<size_t>(j)] = label[static_cast<size_t>(root)];
  }
  cols.assign(static_cast<size_t>(blocks), {});
  rows.assign(static_cast<size_t>(blocks), {});
  for (int j = 0; j < mi; ++j) cols[static_cast<size_t>(label[static_cast<size_t>(j)])].push_back(j);
  outside.setOnes(r, m);
  for (Eigen::Index i = 0; i < r; ++i) {
    for (int j = 0; j < mi; ++j) {
      if (B(i, j) == 0.0) continue;
      const auto b = static_cast<size_t>(label[static_cast<size_t>(j)]);
      rows[b].push_back(static_cast<int>(i));
      for (int jj : cols[b]) outside(i, jj) = 0.0;
      break;
    }
  }
  return true;
}

bool ColumnBlocks::square() const {
  for (size_t b = 0; b < cols.size(); ++b)
    if (rows[b].size() != cols[b].size()) return false;
  return true;
}

}  // namespace projctl
