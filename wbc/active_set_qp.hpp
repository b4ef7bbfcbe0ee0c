// A small dense QP solver for the whole-body QP, run inside the compiled core so that a tick
// needs no solver call from Python. wbc/active_set.py is its readable reference (the same steps
// in numpy); tests/test_wbc_native.py checks both against DAQP on captured ticks.
//
//     min 1/2 x'Hx + g'x   s.t.   lo <= C x <= up      (rows with eq[i]: C_i x = lo_i = up_i)
//
// H is positive definite (the QP's regularisation makes it so). With H = L L' and B = L^-1 C',
// fixing a working set W of rows at their bounds b_W gives, from H x + g + C_W' lambda = 0,
//
//     x = -L^-T (z + B_W lambda),   z = L^-1 g,   (B_W' B_W) lambda = -(b_W + B_W' z)
//
// so every row's value is C x = -(B' z + B' B_W lambda): one m x m Gram matrix per tick, then
// each iteration is a k x k solve (k = rows in W). The iteration (a primal-dual active-set
// method): drop the active row whose multiplier has the wrong sign for its bound, else add the
// most violated inactive row, else stop. It starts from the last tick's active set, which is
// nearly always the answer (one solve). The result is returned only if it satisfies the KKT
// conditions (primal feasible, multipliers of the right sign; stationarity holds by
// construction), so it is the QP's unique optimum. A start that holds dependent rows is dropped
// once for the equalities alone; otherwise (a cycle, dependent rows, H not positive definite)
// it reports failure and the caller solves with DAQP.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include <cmath>
#include <vector>

namespace active_set {

using Vec = Eigen::VectorXd;
using MatR = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct Result {
  bool ok = false;
  int iterations = 0;
};

// active[i]: +1 row i held at its upper bound, -1 at its lower bound, 0 free (equalities are
// always held). In: the starting guess; out: the optimal active set (when ok).
inline Result solve(const MatR& H, const Vec& g, const MatR& C, const Vec& lo, const Vec& up,
                    const std::vector<bool>& eq, std::vector<int>& active, Vec& x, int max_iter,
                    double primal_tol = 1e-9, double dual_tol = 1e-9) {
  Result result;
  const int n = static_cast<int>(H.rows()), m = static_cast<int>(C.rows());
  const Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() != Eigen::Success) return result;
  const Eigen::MatrixXd B = llt.matrixL().solve(C.transpose());   // n x m
  const Vec z = llt.matrixL().solve(g);
  const Eigen::MatrixXd G = B.transpose() * B;                      // m x m
  const Vec r = B.transpose() * z;
  active.resize(m, 0);
  std::vector<int> W;
  Vec lambda, Cx(m), bW, rhs;
  Eigen::MatrixXd GWW;
  bool restarted = false;
  for (int it = 0; it < max_iter; ++it) {
    result.iterations = it + 1;
    W.clear();
    for (int i = 0; i < m; ++i)
      if (eq[i] || active[i] != 0) W.push_back(i);
    const int k = static_cast<int>(W.size());
    GWW.resize(k, k);
    rhs.resize(k);
    for (int a = 0; a < k; ++a) {
      const int i = W[a];
      const double bound = (eq[i] || active[i] < 0) ? lo[i] : up[i];
      rhs[a] = -(bound + r[i]);
      for (int b = 0; b < k; ++b) GWW(a, b) = G(i, W[b]);
    }
    if (k > 0) {
      const Eigen::LDLT<Eigen::MatrixXd> ldlt(GWW);
      // dependent rows in W: the Gram matrix is singular and the multipliers are not unique
      const Vec d = ldlt.vectorD().cwiseAbs();
      if (ldlt.info() != Eigen::Success || d.minCoeff() <= 1e-12 * std::max(1.0, d.maxCoeff())) {
        // a start that held dependent rows: once, start again from the equalities alone
        if (restarted) return result;
        restarted = true;
        std::fill(active.begin(), active.end(), 0);
        continue;
      }
      lambda = ldlt.solve(rhs);
    } else {
      lambda.resize(0);
    }
    Cx = -r;
    for (int a = 0; a < k; ++a) Cx.noalias() -= G.col(W[a]) * lambda[a];
    // a held inequality whose multiplier pulls the wrong way: release the worst one
    int drop = -1;
    double worst = -dual_tol * std::max(1.0, lambda.size() ? lambda.cwiseAbs().maxCoeff() : 0.0);
    for (int a = 0; a < k; ++a) {
      const int i = W[a];
      if (eq[i]) continue;
      const double signed_lambda = active[i] * lambda[a];   // >= 0 when the bound is binding
      if (signed_lambda < worst) {
        worst = signed_lambda;
        drop = i;
      }
    }
    if (drop >= 0) {
      active[drop] = 0;
      continue;
    }
    // else the most violated free row goes to its violated bound
    int add = -1, side = 0;
    double most = 0.0;
    for (int i = 0; i < m; ++i) {
      if (eq[i] || active[i] != 0) continue;
      const double above = Cx[i] - up[i], below = lo[i] - Cx[i];
      const double tol = primal_tol * std::max(1.0, std::abs(Cx[i]));
      if (above > tol && above > most) most = above, add = i, side = 1;
      if (below > tol && below > most) most = below, add = i, side = -1;
    }
    if (add >= 0) {
      active[add] = side;
      continue;
    }
    Vec t = z;
    for (int a = 0; a < k; ++a) t.noalias() += B.col(W[a]) * lambda[a];
    x = -llt.matrixU().solve(t);
    result.ok = x.allFinite();
    return result;
  }
  return result;   // no active set found within max_iter (a cycle): the caller uses DAQP
}

}  // namespace active_set
