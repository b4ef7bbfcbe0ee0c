// The whole-body QP's per-tick work in C++: Pinocchio's dynamics terms, the task rows and the
// QP's matrices. The Python in dynamics.py, whole_body_qp.py and tasks/ is the readable reference
// of every line here; tests/test_wbc_native.py checks that both give the same numbers.
//
// Why it exists: the QP itself takes ~20 us, but building it from Python costs ~300 us per tick
// in calls on tiny numpy arrays. The QP is solved here too (active_set_qp.hpp); where that
// solver cannot certify an answer, Python takes the matrices to DAQP or proxsuite.
//
// Built on first use by native.py (g++, Pinocchio's headers from the `pin` wheel, Eigen from
// `cmeel-eigen`, pybind11), header-only: nothing here links against a Pinocchio library.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include "active_set_qp.hpp"

#include <cmath>
#include <optional>
#include <vector>

namespace py = pybind11;
namespace pin = pinocchio;

using Vec = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using MatR = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Mat6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using BoolArray = py::array_t<bool, py::array::c_style | py::array::forcecast>;

constexpr double kInf = 1e10;       // contacts.py's INF: DAQP's "no bound"
constexpr int kDaqpEquality = 5;    // DAQP's sense flag for an equality row

enum JointType { kFreeFlyer = 0, kRX = 1, kRY = 2, kRZ = 3, kRevoluteUnaligned = 4 };

class WBCCore {
 public:
  // The model is rebuilt joint by joint from the Python Pinocchio model (native.py extracts it):
  // per joint its type, parent, placement in the parent (R row-major, then p: 12 numbers) and
  // inertia (mass, CoM lever, 3x3 rotational inertia about the CoM: 13 numbers) and axis (a
  // revolute joint's, in its own frame: 3 numbers).
  WBCCore(const std::vector<int>& types, const std::vector<int>& parents, const MatR& placements,
          const MatR& inertias, const MatR& axes, const Vec& armature, const Vec3& gravity,
          const std::vector<int>& foot_parents, const MatR& foot_placements,
          const std::vector<bool>& flat)
      : flat_(flat) {
    for (size_t j = 0; j < types.size(); ++j) {
      pin::SE3 placement(row_rotation(placements, j), placements.row(j).segment<3>(9).transpose());
      const std::string name = "joint" + std::to_string(j + 1);
      pin::JointIndex id;
      switch (types[j]) {
        case kFreeFlyer: id = model_.addJoint(parents[j], pin::JointModelFreeFlyer(), placement, name); break;
        case kRX: id = model_.addJoint(parents[j], pin::JointModelRX(), placement, name); break;
        case kRY: id = model_.addJoint(parents[j], pin::JointModelRY(), placement, name); break;
        case kRZ: id = model_.addJoint(parents[j], pin::JointModelRZ(), placement, name); break;
        case kRevoluteUnaligned:
          id = model_.addJoint(parents[j], pin::JointModelRevoluteUnaligned(axes.row(j).transpose().eval()),
                               placement, name);
          break;
        default: throw std::invalid_argument("unsupported joint type " + std::to_string(types[j]));
      }
      Mat3 I = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(inertias.row(j).data() + 4);
      model_.appendBodyToJoint(id, pin::Inertia(inertias(j, 0), inertias.row(j).segment<3>(1).transpose(), I),
                               pin::SE3::Identity());
    }
    model_.armature = armature;
    model_.gravity.linear(gravity);
    for (size_t i = 0; i < foot_parents.size(); ++i) {
      pin::SE3 placement(row_rotation(foot_placements, i), foot_placements.row(i).segment<3>(9).transpose());
      feet_.push_back(model_.addFrame(pin::Frame("foot" + std::to_string(i), foot_parents[i], placement,
                                                 pin::OP_FRAME)));
    }
    data_ = pin::Data(model_);
    nv_ = model_.nv;
    nj_ = nv_ - 6;
    // each foot's rows in the stacked Jacobian: 6 for a flat sole, 3 for a point foot
    int r = 0;
    for (bool f : flat_) {
      foot_row_.push_back(r);
      r += f ? 6 : 3;
    }
    J_all_ = MatR::Zero(r, nv_);
    Jdot_v_all_ = Vec::Zero(r);
    foot_pos_ = MatR::Zero(feet_.size(), 3);
    foot_rot_ = MatR::Zero(feet_.size(), 9);
    leg_dofs_.resize(feet_.size());
    J6_ = Mat6x::Zero(6, nv_);
  }

  int nv() const { return nv_; }

  // dynamics.py RobotDynamics.update: returns (R, foot_pos, foot_rot (n x 9), com, vcom)
  py::tuple update(const Vec& q, const Vec& v) {
    q_ = q;
    v_ = v;
    pin::computeAllTerms(model_, data_, q_, v_);  // leaves data_.a at qdd = 0 (dynamics.py)
    pin::updateFramePlacements(model_, data_);
    M_ = data_.M;  // Pinocchio fills the upper triangle only
    M_.triangularView<Eigen::StrictlyLower>() = M_.transpose().triangularView<Eigen::StrictlyLower>();
    h_ = data_.nle;
    R_ = data_.oMi[1].rotation();
    for (size_t i = 0; i < feet_.size(); ++i) {
      J6_.setZero();
      pin::getFrameJacobian(model_, data_, feet_[i], pin::LOCAL_WORLD_ALIGNED, J6_);
      pin::Motion acc = pin::getFrameClassicalAcceleration(model_, data_, feet_[i], pin::LOCAL_WORLD_ALIGNED);
      const int rows = flat_[i] ? 6 : 3;
      J_all_.middleRows(foot_row_[i], rows) = J6_.topRows(rows);
      if (flat_[i])
        Jdot_v_all_.segment<6>(foot_row_[i]) = acc.toVector();
      else
        Jdot_v_all_.segment<3>(foot_row_[i]) = acc.linear();
      const pin::SE3& oMf = data_.oMf[feet_[i]];
      foot_pos_.row(i) = oMf.translation().transpose();
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(foot_rot_.row(i).data()) = oMf.rotation();
    }
    return py::make_tuple(MatR(R_), foot_pos_, foot_rot_, Vec3(data_.com[0]), Vec3(data_.vcom[0]));
  }

  MatR M() const { return M_; }
  Vec h() const { return h_; }
  MatR J_all() const { return J_all_; }
  Vec Jdot_v_all() const { return Jdot_v_all_; }

  void set_leg_dofs(const std::vector<std::vector<int>>& dofs) {
    leg_dofs_ = dofs;
    leg_dofs_.resize(feet_.size());   // none given: no foot's rows are projected
  }

  // whole_body_qp.py _layout: the wrench columns of the stance feet after qdd, H = eps I, g = 0
  void begin(BoolArray stance, double regularization) {
    auto s = stance.unchecked<1>();
    offsets_.assign(feet_.size(), -1);
    stance_rows_.clear();
    int off = nv_;
    for (size_t i = 0; i < feet_.size(); ++i) {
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
    const Vec3 error = pin::log3(Mat3(R_ref * R_.transpose()));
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
    for (size_t i = 0; i < feet_.size(); ++i) {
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
        const Vec3 err = pin::log3(Mat3(*sole_rotation * Rf.transpose()));
        const Vec3 alpha = orientation_kp * err - orientation_kd * (Ja * v_);
        add_rows(0, Ja, alpha - Jdot_v_all_.segment<3>(foot_row_[i] + 3), weight);
      }
    }
  }

  // whole_body_qp.py _solve: the stance-feet cost, then all constraint rows in one matrix
  // (contacts, torque limits if asked, the 6 floating-base equalities last), kept for `solve`
  // and `matrices`.
  void finish(bool torque_limits, double contact_weight, double mu, double fz_min, double fz_max,
                   double toe, double heel, double half_width, double mu_z, const Vec& effort) {
    if (Js_.rows() > 0) {
      H_.topLeftCorner(nv_, nv_) += contact_weight * (Js_.transpose() * Js_);
      g_.head(nv_) += contact_weight * (Js_.transpose() * Jdot_v_s_);
    }
    int n_contact = 0;
    for (size_t i = 0; i < feet_.size(); ++i)
      if (offsets_[i] >= 0) n_contact += flat_[i] ? 11 : 5;
    const int n_in = n_contact + (torque_limits ? nj_ : 0);
    C_ = MatR::Zero(n_in + 6, n_);
    lo_ = Vec::Zero(n_in + 6);
    up_ = Vec::Zero(n_in + 6);
    MatR& C = C_;
    Vec &lo = lo_, &up = up_;
    int r = 0;
    for (size_t i = 0; i < feet_.size(); ++i) {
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
  static Mat3 row_rotation(const MatR& rows, size_t j) {
    return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rows.row(j).data());
  }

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

  pin::Model model_;
  pin::Data data_;
  std::vector<pin::FrameIndex> feet_;
  std::vector<bool> flat_;
  std::vector<int> foot_row_;
  std::vector<std::vector<int>> leg_dofs_;
  int nv_ = 0, nj_ = 0, n_ = 0;
  Vec q_, v_, h_, Jdot_v_all_, g_, Jdot_v_s_;
  MatR M_, J_all_, foot_pos_, foot_rot_, H_, Js_, C_;
  Vec lo_, up_;
  std::vector<bool> eq_;
  active_set::Solver qp_;
  Mat3 R_;
  Mat6x J6_;
  std::vector<int> offsets_, stance_rows_;
};

PYBIND11_MODULE(_wbc_core, m) {
  m.doc() = "The whole-body QP's per-tick work (dynamics terms, task rows, QP matrices) in C++";
  py::class_<WBCCore>(m, "WBCCore")
      .def(py::init<const std::vector<int>&, const std::vector<int>&, const MatR&, const MatR&, const MatR&, const Vec&,
                    const Vec3&, const std::vector<int>&, const MatR&, const std::vector<bool>&>())
      .def_property_readonly("nv", &WBCCore::nv)
      .def("update", &WBCCore::update)
      .def("M", &WBCCore::M)
      .def("h", &WBCCore::h)
      .def("J_all", &WBCCore::J_all)
      .def("Jdot_v_all", &WBCCore::Jdot_v_all)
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
