// The whole-body QP's per-tick work in C++: the task rows, the QP's matrices and its solve. The
// Python in whole_body_qp.py and tasks/ is the readable reference of every line here;
// tests/test_wbc_native.py checks that both give the same numbers.
//
// Why it exists: the QP itself takes ~20 us, but building it from Python costs ~300 us per tick
// in calls on tiny numpy arrays. The QP is solved here too (active_set_qp.hpp); where that
// solver cannot certify an answer, Python takes the matrices to DAQP or proxsuite.
//
// The dynamics terms (M, h, the feet's Jacobians and drift terms) come in from Pinocchio's Python
// bindings each tick (`set_terms`): including Pinocchio's headers here would make the first build
// take minutes and ~4 GB of memory, for the same numbers. Eigen and pybind11 only.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Dense>

#include "active_set_qp.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <vector>

namespace py = pybind11;

using Vec = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using MatR = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using BoolArray = py::array_t<bool, py::array::c_style | py::array::forcecast>;

constexpr double kInf = 1e10;       // contacts.py's INF: DAQP's "no bound"
constexpr int kDaqpEquality = 5;    // DAQP's sense flag for an equality row

// The rotation vector of R (the inverse of Rodrigues' formula), as pin.log3 computes it: the
// angle from the trace, the axis from the skew part, a series near zero, and near pi the axis
// from the symmetric part (where the skew part vanishes).
Vec3 log3(const Mat3& R) {
  const double c = std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0);
  const double theta = std::acos(c);
  const Vec3 skew(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  if (theta < 1e-4) return (0.5 + theta * theta / 12.0) * skew;   // theta / (2 sin theta), expanded
  if (theta < M_PI - 1e-3) return theta / (2.0 * std::sin(theta)) * skew;
  // R = I + (1 - cos) (a a^T - I) near pi: a_i^2 = (R_ii - cos) / (1 - cos), signs from the skew part
  Vec3 axis;
  for (int i = 0; i < 3; ++i) axis(i) = std::sqrt(std::max(0.0, (R(i, i) - c) / (1.0 - c)));
  int k;
  axis.maxCoeff(&k);
  for (int i = 0; i < 3; ++i)
    if (i != k && (R(i, k) + R(k, i)) < 0) axis(i) = -axis(i);
  if (skew(k) < 0) axis = -axis;
  return theta * axis.normalized();
}

class WBCCore {
 public:
  // nv: the model's velocity dimension (6 free-flyer rows first); flat: per foot, a 6-row sole
  // (true) or a 3-row point foot.
  WBCCore(int nv, const std::vector<bool>& flat) : flat_(flat), nv_(nv), nj_(nv - 6) {
    // each foot's rows in the stacked Jacobian: 6 for a flat sole, 3 for a point foot
    int r = 0;
    for (bool f : flat_) {
      foot_row_.push_back(r);
      r += f ? 6 : 3;
    }
    n_rows_ = r;
    leg_dofs_.resize(flat_.size());
  }

  int nv() const { return nv_; }

  // dynamics.py RobotDynamics.update's results for this tick: Pinocchio's (q, v), M (full), h,
  // the base rotation, the stacked foot Jacobian and drift terms, and per foot its position and
  // rotation (n x 9, row-major; zeros for point feet).
  void set_terms(const Vec& q, const Vec& v, const MatR& M, const Vec& h, const Mat3& R, const MatR& J_all,
                 const Vec& Jdot_v_all, const MatR& foot_pos, const MatR& foot_rot) {
    if (v.size() != nv_ || M.rows() != nv_ || M.cols() != nv_ || h.size() != nv_ || J_all.rows() != n_rows_ ||
        J_all.cols() != nv_ || Jdot_v_all.size() != n_rows_ || foot_pos.rows() != (int)flat_.size() ||
        foot_rot.rows() != (int)flat_.size())
      throw std::invalid_argument("set_terms: the terms' sizes do not match the core's model");
    q_ = q;
    v_ = v;
    M_ = M;
    h_ = h;
    R_ = R;
    J_all_ = J_all;
    Jdot_v_all_ = Jdot_v_all;
    foot_pos_ = foot_pos;
    foot_rot_ = foot_rot;
  }

  void set_leg_dofs(const std::vector<std::vector<int>>& dofs) {
    leg_dofs_ = dofs;
    leg_dofs_.resize(flat_.size());   // none given: no foot's rows are projected
  }

  // whole_body_qp.py _layout: the wrench columns of the stance feet after qdd, H = eps I, g = 0
  void begin(BoolArray stance, double regularization) {
    auto s = stance.unchecked<1>();
    offsets_.assign(flat_.size(), -1);
    stance_rows_.clear();
    int off = nv_;
    for (size_t i = 0; i < flat_.size(); ++i) {
      if (!s(i)) continue;
      offsets_[i] = off;
      const int rows = flat_[i] ? 6 : 3;
      off += rows;
      for (int k = 0; k < rows; ++k) stance_rows_.push_back(foot_row_[i] + k);
    }
    n_ = off;
    H_ = MatR::Identity(n_, n_) * regularization;
    g_ = Vec::Zero(n_);
    Js_.resize(stance_rows_.size(), nv_);
    Jdot_v_s_.resize(stance_rows_.size());
    for (size_t k = 0; k < stance_rows_.size(); ++k) {
      Js_.row(k) = J_all_.row(stance_rows_[k]);
      Jdot_v_s_(k) = Jdot_v_all_(stance_rows_[k]);
    }
  }

  // tasks/base_orientation.py
  void add_orientation(double kp, double kd, double weight, const Mat3& R_ref, const Vec3& omega_ref,
                       std::optional<Vec3> alpha_ref, std::optional<Vec3> axis) {
    const Vec3 omega_world = R_ * v_.segment<3>(3);
    const Vec3 error = log3(Mat3(R_ref * R_.transpose()));
    Vec3 alpha = kp * error + kd * (omega_ref - omega_world);
    if (alpha_ref) alpha += *alpha_ref;
    if (!axis) {
      add_diagonal(3, Vec3::Ones(), R_.transpose() * alpha, weight);
      return;
    }
    const Mat3 P = Mat3::Identity() - (*axis) * axis->transpose();
    add_rows(3, P * R_, P * alpha, weight);
  }

  // tasks/base_position.py
  void add_position(double kp, double kd, double weight, const Vec3& axes_weight, const Vec3& p_ref,
                    const Vec3& v_ref, const Vec3& a_ref) {
    const Vec3 v_local = v_.head<3>(), w_local = v_.segment<3>(3);
    const Vec3 v_world = R_ * v_local;
    const Vec3 acc_world = kp * (p_ref - q_.head<3>()) + kd * (v_ref - v_world) + a_ref;
    const Mat3 W = axes_weight.cwiseSqrt().asDiagonal();
    // Pinocchio's free-flyer acceleration is d/dt of the body-frame velocity
    const Vec3 b = R_.transpose() * acc_world - w_local.cross(v_local);
    add_rows(0, W * R_, W * (R_ * b), weight);
  }

  // tasks/posture.py (sqrt_weights: the square roots of the per-joint weights)
  void add_posture(double kp, double kd, double weight, const Vec& sqrt_weights, const Vec& q_ref) {
    const Vec qdd_des = kp * (q_ref - q_.tail(nj_)) - kd * v_.tail(nj_);
    add_diagonal(6, sqrt_weights, qdd_des.cwiseProduct(sqrt_weights), weight);
  }

  // tasks/force_tracking.py; planned: foot -> wrench (3 or 6)
  // planned: foot -> wrench (3 or 6 entries), a dict or, for point feet, the rows of an array
  void add_force(double weight, double tangential_weight, py::object planned) {
    const int nw = n_ - nv_;
    if (nw == 0) return;
    Vec b = Vec::Zero(nw);
    std::vector<int> offs;
    for (size_t i = 0; i < flat_.size(); ++i) {
      if (offsets_[i] < 0) continue;
      Vec w = planned[py::int_(i)].cast<Vec>();
      b.segment(offsets_[i] - nv_, w.size()) = w;
      offs.push_back(offsets_[i] - nv_);
    }
    Vec diagonal = Vec::Ones(nw);
    if (tangential_weight > 0) {
      const double scale = std::sqrt(1.0 + tangential_weight / weight);
      double fz_sum = 0, fx_sum = 0, fy_sum = 0;
      for (int o : offs) {
        diagonal(o) = diagonal(o + 1) = scale;
        fz_sum += std::max(b(o + 2), 0.0);
        fx_sum += b(o);
        fy_sum += b(o + 1);
      }
      for (int o : offs) {
        const double share = std::max(b(o + 2), 0.0) / std::max(fz_sum, 1e-9);
        b(o) = share * fx_sum;
        b(o + 1) = share * fy_sum;
      }
    }
    add_diagonal(nv_, diagonal, b, weight);
  }

  // tasks/swing_foot.py; targets: foot -> (p, v, a) in world; sole_rotation for flat soles
  void add_swing(double kp, double kd, double weight, double orientation_kp, double orientation_kd,
                 py::dict targets, std::optional<Mat3> sole_rotation) {
    for (auto item : targets) {
      const int i = item.first.cast<int>();
      py::sequence ref = item.second.cast<py::sequence>();
      const Vec3 p_ref = ref[0].cast<Vec3>(), v_ref = ref[1].cast<Vec3>(), a_ref = ref[2].cast<Vec3>();
      const auto J = J_all_.middleRows(foot_row_[i], 3);
      const Vec3 a_des = a_ref + kp * (p_ref - foot_pos_.row(i).transpose()) + kd * (v_ref - J * v_);
      const Vec3 b = a_des - Jdot_v_all_.segment<3>(foot_row_[i]);
      const std::vector<int>& dofs = leg_dofs_[i];
      bool projected = false;
      if (!dofs.empty() && dofs.size() < 3) {
        // track only what the leg's own joints can move the foot along
        Eigen::MatrixXd leg(3, dofs.size());
        for (size_t k = 0; k < dofs.size(); ++k) leg.col(k) = J.col(dofs[k]);
        Eigen::JacobiSVD<Eigen::MatrixXd> svd(leg, Eigen::ComputeThinU);
        const Vec& sing = svd.singularValues();
        const double tol = 1e-6 * std::max(sing.maxCoeff(), 1e-12);
        int keep = 0;
        for (int k = 0; k < sing.size(); ++k) keep += sing(k) > tol;
        if (keep < 3) {
          const Eigen::MatrixXd U = svd.matrixU().leftCols(keep);
          add_rows(0, U.transpose() * J, U.transpose() * b, weight);
          projected = true;
        }
      }
      if (!projected) add_rows(0, J, b, weight);
      if (flat_[i] && sole_rotation) {
        const auto Ja = J_all_.middleRows(foot_row_[i] + 3, 3);
        const Mat3 Rf = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(foot_rot_.row(i).data());
        const Vec3 err = log3(Mat3(*sole_rotation * Rf.transpose()));
        const Vec3 alpha = orientation_kp * err - orientation_kd * (Ja * v_);
        add_rows(0, Ja, alpha - Jdot_v_all_.segment<3>(foot_row_[i] + 3), weight);
      }
    }
  }

  // whole_body_qp.py _solve: the stance-feet cost, then all constraint rows in one matrix
  // (contacts, torque limits if asked, joint-acceleration bounds where qdd_lo is not empty, the
  // 6 floating-base equalities last), kept for `solve` and `matrices`.
  void finish(bool torque_limits, double contact_weight, double mu, double fz_min, double fz_max,
                   double toe, double heel, double half_width, double mu_z, const Vec& effort,
                   const Vec& qdd_lo, const Vec& qdd_hi) {
    if (Js_.rows() > 0) {
      H_.topLeftCorner(nv_, nv_) += contact_weight * (Js_.transpose() * Js_);
      g_.head(nv_) += contact_weight * (Js_.transpose() * Jdot_v_s_);
    }
    int n_contact = 0;
    for (size_t i = 0; i < flat_.size(); ++i)
      if (offsets_[i] >= 0) n_contact += flat_[i] ? 11 : 5;
    const int joint_rows = qdd_lo.size() > 0 ? nj_ : 0;
    const int n_in = n_contact + (torque_limits ? nj_ : 0) + joint_rows;
    C_ = MatR::Zero(n_in + 6, n_);
    lo_ = Vec::Zero(n_in + 6);
    up_ = Vec::Zero(n_in + 6);
    MatR& C = C_;
    Vec &lo = lo_, &up = up_;
    int r = 0;
    for (size_t i = 0; i < flat_.size(); ++i) {
      const int c = offsets_[i];
      if (c < 0) continue;
      // contacts.py point_contact_rows: |fx|, |fy| <= mu fz, fz_min <= fz <= fz_max
      const double pyramid[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
      for (int k = 0; k < 4; ++k) {
        C(r + k, c) = pyramid[k][0];
        C(r + k, c + 1) = pyramid[k][1];
        C(r + k, c + 2) = -mu;
        lo(r + k) = -kInf;
      }
      C(r + 4, c + 2) = 1.0;
      lo(r + 4) = fz_min;
      up(r + 4) = fz_max;
      r += 5;
      if (!flat_[i]) continue;
      // flat_contact_rows: the CoP and torsion rows on the moment, in the sole's current axes
      const double limits[3][2] = {{heel, toe}, {half_width, half_width}, {mu_z, mu_z}};
      const int axes[3] = {1, 0, 2};  // the sole's y, x and z axes
      for (int k = 0; k < 3; ++k) {
        const Vec3 axis(foot_rot_(i, axes[k]), foot_rot_(i, 3 + axes[k]), foot_rot_(i, 6 + axes[k]));
        for (int s = 0; s < 2; ++s) {
          C(r, c + 2) = -limits[k][s];
          C.row(r).segment<3>(c + 3) = (s == 0 ? 1.0 : -1.0) * axis.transpose();
          lo(r) = -kInf;
          ++r;
        }
      }
    }
    const int nw = n_ - nv_;
    if (torque_limits) {
      C.block(r, 0, nj_, nv_) = M_.bottomRows(nj_);
      if (nw) C.block(r, nv_, nj_, nw) = -Js_.rightCols(nj_).transpose();
      lo.segment(r, nj_) = -effort - h_.tail(nj_);
      up.segment(r, nj_) = effort - h_.tail(nj_);
    }
    if (joint_rows) {
      const int j = n_in - joint_rows;
      C.block(j, 6, nj_, nj_).setIdentity();
      lo.segment(j, nj_) = qdd_lo;
      up.segment(j, nj_) = qdd_hi;
    }
    // the floating-base rows of the equation of motion, M_b qdd - J_b^T w = -h_b
    C.block(n_in, 0, 6, nv_) = M_.topRows(6);
    if (nw) C.block(n_in, nv_, 6, nw) = -Js_.leftCols(6).transpose();
    lo.tail(6) = -h_.head(6);
    up.tail(6) = -h_.head(6);
    eq_.assign(n_in + 6, false);
    std::fill(eq_.end() - 6, eq_.end(), true);
  }

  // The QP of the last `finish` for DAQP or proxsuite: (H, g, C, lo, up, sense).
  py::tuple matrices() const {
    Eigen::VectorXi sense = Eigen::VectorXi::Zero(C_.rows());
    sense.tail(6).setConstant(kDaqpEquality);
    return py::make_tuple(H_, g_, C_, lo_, up_, sense);
  }

  // Solve the QP of the last `finish` (active_set_qp.hpp), starting from the active set
  // `start` (one int per row: +1 upper, -1 lower, 0 free; None: nothing held). Returns
  // (ok, x, active set, iterations); x is empty when not ok.
  py::tuple solve(const std::optional<Eigen::VectorXi>& start, int max_iter) {
    std::vector<int> active(C_.rows(), 0);
    if (start && start->size() == C_.rows())
      for (int i = 0; i < C_.rows(); ++i) active[i] = (*start)[i];
    Vec x;
    const active_set::Result res = qp_.solve(H_, g_, C_, lo_, up_, eq_, active, x, max_iter);
    Eigen::VectorXi out = Eigen::Map<Eigen::VectorXi>(active.data(), active.size());
    if (!res.ok) x.resize(0);
    return py::make_tuple(res.ok, x, out, res.iterations);
  }

  // tau = M_j qdd + h_j - sum J_i,j^T w_i, clipped to the effort limits; returns (qdd, tau)
  py::tuple torques(const Vec& x, const Vec& effort) const {
    const Vec qdd = x.head(nv_);
    Vec tau = M_.bottomRows(nj_) * qdd + h_.tail(nj_);
    if (n_ > nv_) tau -= Js_.rightCols(nj_).transpose() * x.tail(n_ - nv_);
    return py::make_tuple(qdd, tau.cwiseMax(-effort).cwiseMin(effort));
  }

 private:
  // weight ||diag(a) x[s:s+k] - b||^2
  void add_diagonal(int s, const Vec& a, const Vec& b, double weight) {
    const Vec wa = weight * a;
    H_.diagonal().segment(s, a.size()) += wa.cwiseProduct(a);
    g_.segment(s, a.size()) -= wa.cwiseProduct(b);
  }

  // weight ||A x[s:s+A.cols()] - b||^2
  template <typename DerivedA, typename DerivedB>
  void add_rows(int s, const Eigen::MatrixBase<DerivedA>& A, const Eigen::MatrixBase<DerivedB>& b, double weight) {
    const Eigen::MatrixXd WA = weight * A;
    const int k = A.cols();
    H_.block(s, s, k, k) += WA.transpose() * A;
    g_.segment(s, k) -= WA.transpose() * b;
  }

  std::vector<bool> flat_;
  std::vector<int> foot_row_;
  std::vector<std::vector<int>> leg_dofs_;
  int nv_ = 0, nj_ = 0, n_ = 0, n_rows_ = 0;
  Vec q_, v_, h_, Jdot_v_all_, g_, Jdot_v_s_;
  MatR M_, J_all_, foot_pos_, foot_rot_, H_, Js_, C_;
  Vec lo_, up_;
  std::vector<bool> eq_;
  active_set::Solver qp_;
  Mat3 R_ = Mat3::Identity();
  std::vector<int> offsets_, stance_rows_;
};

PYBIND11_MODULE(_wbc_core, m) {
  m.doc() = "The whole-body QP's per-tick work (task rows, QP matrices, solve) in C++";
  m.def("log3", &log3, "the rotation vector of a rotation matrix (pin.log3's numbers)");
  py::class_<WBCCore>(m, "WBCCore")
      .def(py::init<int, const std::vector<bool>&>(), py::arg("nv"), py::arg("flat"))
      .def_property_readonly("nv", &WBCCore::nv)
      .def("set_terms", &WBCCore::set_terms)
      .def("set_leg_dofs", &WBCCore::set_leg_dofs)
      .def("begin", &WBCCore::begin)
      .def("add_orientation", &WBCCore::add_orientation)
      .def("add_position", &WBCCore::add_position)
      .def("add_posture", &WBCCore::add_posture)
      .def("add_force", &WBCCore::add_force)
      .def("add_swing", &WBCCore::add_swing)
      .def("finish", &WBCCore::finish)
      .def("matrices", &WBCCore::matrices)
      .def("solve", &WBCCore::solve, py::arg("start"), py::arg("max_iter"))
      .def("torques", &WBCCore::torques);
}
