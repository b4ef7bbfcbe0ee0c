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
// so every row's value is C x = -B' (z + B_W lambda): one triangular solve for B per QP, then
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
class Solver {
 public:
  // active[i]: +1 row i held at its upper bound, -1 at its lower bound, 0 free (equalities are
  // always held). In: the starting guess; out: the optimal active set (when ok). The work
  // arrays are members, kept between calls: at these sizes allocation is a good part of a solve.
  Result solve(const MatR& H, const Vec& g, const MatR& C, const Vec& lo, const Vec& up,
               const std::vector<bool>& eq, std::vector<int>& active, Vec& x, int max_iter,
               double primal_tol = 1e-9, double dual_tol = 1e-9) {
    Result result;
    const int n = static_cast<int>(H.rows()), m = static_cast<int>(C.rows());
    llt_.compute(H);
    if (llt_.info() != Eigen::Success) return result;
    B_ = C.transpose();
    llt_.matrixL().solveInPlace(B_);                 // B = L^-1 C'   (n x m)
    z_ = llt_.matrixL().solve(g);
    r_.noalias() = B_.transpose() * z_;
    active.resize(m, 0);
    bool restarted = false;
    for (int it = 0; it < max_iter; ++it) {
      result.iterations = it + 1;
      W_.clear();
      for (int i = 0; i < m; ++i)
        if (eq[i] || active[i] != 0) W_.push_back(i);
      const int k = static_cast<int>(W_.size());
      BW_.resize(n, k);
      rhs_.resize(k);
      for (int a = 0; a < k; ++a) {
        const int i = W_[a];
        BW_.col(a) = B_.col(i);
        const double bound = (eq[i] || active[i] < 0) ? lo[i] : up[i];
        rhs_[a] = -(bound + r_[i]);
      }
      lambda_.resize(k);
      if (k > 0) {
        GWW_.resize(k, k);
        GWW_.noalias() = BW_.transpose() * BW_;
        ldlt_.compute(GWW_);
        // dependent rows in W: the Gram matrix is singular and the multipliers are not unique
        const Vec& d = ldlt_.vectorD();
        const double dmax = d.cwiseAbs().maxCoeff(), dmin = d.cwiseAbs().minCoeff();
        if (ldlt_.info() != Eigen::Success || dmin <= 1e-12 * std::max(1.0, dmax)) {
          // a start that held dependent rows: once, start again from the equalities alone
          if (restarted) return result;
          restarted = true;
          std::fill(active.begin(), active.end(), 0);
          continue;
        }
        lambda_ = ldlt_.solve(rhs_);
      }
      t_ = z_;
      if (k > 0) t_.noalias() += BW_ * lambda_;      // x = -L^-T t
      Cx_.noalias() = -(B_.transpose() * t_);        // every row's value C x
      // a held inequality whose multiplier pulls the wrong way: release the worst one
      int drop = -1;
      double worst = -dual_tol * std::max(1.0, k ? lambda_.cwiseAbs().maxCoeff() : 0.0);
      for (int a = 0; a < k; ++a) {
        const int i = W_[a];
        if (eq[i]) continue;
        const double signed_lambda = active[i] * lambda_[a];   // >= 0 when the bound is binding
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
        const double above = Cx_[i] - up[i], below = lo[i] - Cx_[i];
        const double tol = primal_tol * std::max(1.0, std::abs(Cx_[i]));
        if (above > tol && above > most) most = above, add = i, side = 1;
        if (below > tol && below > most) most = below, add = i, side = -1;
      }
      if (add >= 0) {
        active[add] = side;
        continue;
      }
      x = -(llt_.matrixU().solve(t_));
      result.ok = x.allFinite();
      return result;
    }
    return result;   // no active set found within max_iter (a cycle): the caller uses DAQP
  }

 private:
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::LDLT<Eigen::MatrixXd> ldlt_;
  Eigen::MatrixXd B_, BW_, GWW_;
  Vec z_, r_, rhs_, lambda_, t_, Cx_;
  std::vector<int> W_;
};

}  // namespace active_set
