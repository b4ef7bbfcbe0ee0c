// The centroidal MPC's condensed QP, built in C++: what ConvexMPC.solve (convex_mpc.py) does in
// numpy around its solver call, step for step, and that Python stays the reference
// (tests/test_mpc_native.py holds the two to the same matrices and plans). In numpy the solve
// was ~20 small-array calls per foot and step, which cost several times the QP itself; here the
// solver (DAQP, called from Python as before) is most of a solve.
//
// Model and notation: convex_mpc.py's docstring. U stacks one block per (step k, foot i planned
// down): 3 forces for a point foot, 3 forces and 3 moments for a flat sole. The condensed
// prediction is X = free + Su U, where block (k, i) of Su is Ad^(j-k) Bd_i at step j >= k (and 0
// above it), so H = Su' Q Su and g = Su' Q (free - x_ref) are summed over the rows where both
// blocks are non-zero only.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace py = pybind11;
using MatR = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vec = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Mat13 = Eigen::Matrix<double, 13, 13, Eigen::RowMajor>;
using BoolMatR = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatC = Eigen::MatrixXd;     // column-major: the products below run down contiguous columns

namespace {

constexpr double kBig = 1e6;      // the free entries' placeholder bounds (convex_mpc.py's `big`)

struct Block {
  int step, foot, offset, size;
};

// convex_mpc.py's _inv3: the adjugate over the determinant
Mat3 inverse3(const Mat3& m) {
  const double a = m(0, 0), b = m(0, 1), c = m(0, 2), d = m(1, 0), e = m(1, 1), f = m(1, 2), g = m(2, 0),
               h = m(2, 1), i = m(2, 2);
  const double A = e * i - f * h, B = f * g - d * i, C = d * h - e * g;
  const double det = a * A + b * B + c * C;
  if (!std::isfinite(det) || std::abs(det) < 1e-300) throw std::domain_error("singular inertia");
  const double s = 1.0 / det;
  Mat3 inv;
  inv << A * s, (c * h - b * i) * s, (b * f - c * e) * s, B * s, (a * i - c * g) * s, (c * d - a * f) * s, C * s,
      (b * g - a * h) * s, (a * e - b * d) * s;
  return inv;
}

Mat3 skew(const Vec3& r) {
  Mat3 S;
  S << 0.0, -r.z(), r.y(), r.z(), 0.0, -r.x(), -r.y(), r.x(), 0.0;
  return S;
}

}  // namespace

class MPCCore {
 public:
  MPCCore(double mass, int horizon, double dt, const Vec& q_diag, double r_force, double r_moment_factor)
      : mass_(mass), N_(horizon), dt_(dt), q_(q_diag), r_force_(r_force), r_moment_(r_force * r_moment_factor) {
    if (q_.size() != 13) throw std::invalid_argument("q_diag: the 13 state weights of one horizon step");
    q_all_ = q_.replicate(N_, 1);
  }

  void reset() { has_warm_ = false; }

  // The QP of one solve: (nu, H, g, G, lb, ub, init), G U <= 0, lb <= U <= ub, init the warm
  // start (None before the first solve). nu == 0 (no foot down over the horizon): nothing else.
  py::tuple build(const Vec& x0, const MatR& x_ref, const MatR& positions, const std::vector<bool>& flat,
                  const Vec& yaws, py::array_t<bool, py::array::c_style | py::array::forcecast> schedule,
                  const Vec3& com, const Mat3& inertia, double fz_min, double fz_max, double mu, double toe,
                  double heel, double half_width, double mu_z) {
    const int n_feet = static_cast<int>(flat.size());
    if (x0.size() != 13 || x_ref.rows() != N_ || x_ref.cols() != 13 || positions.rows() != n_feet ||
        yaws.size() != n_feet || schedule.ndim() != 2 || schedule.shape(0) != N_ || schedule.shape(1) != n_feet)
      throw std::invalid_argument("MPCCore.build: inconsistent sizes");
    auto sched = schedule.unchecked<2>();
    n_feet_ = n_feet;

    // --- blocks (k-major, as _build_layout), and the down count per step ---
    blocks_.clear();
    int nu = 0;
    std::vector<int> down(N_, 0);
    for (int k = 0; k < N_; ++k)
      for (int i = 0; i < n_feet; ++i)
        if (sched(k, i)) {
          const int size = flat[i] ? 6 : 3;
          blocks_.push_back({k, i, nu, size});
          nu += size;
          ++down[k];
        }
    nu_ = nu;
    if (nu == 0) return py::make_tuple(0);

    // --- model: Ad and its powers, each foot's Bd ---
    Mat13 A = Mat13::Zero();
    const double c = std::cos(x0[2]), s = std::sin(x0[2]);
    A(0, 6) = c, A(0, 7) = s, A(1, 6) = -s, A(1, 7) = c, A(2, 8) = 1.0;
    A(3, 9) = A(4, 10) = A(5, 11) = 1.0;
    A(11, 12) = 1.0;
    const Mat13 A2 = A * A;
    const Mat13 Ad = Mat13::Identity() + A * dt_ + A2 * (dt_ * dt_ / 2);
    Apow_.resize(N_ + 1);
    Apow_[0].setIdentity();
    for (int k = 1; k <= N_; ++k) Apow_[k] = Ad * Apow_[k - 1];
    const Mat3 I_inv = inverse3(inertia);

    // response[i] row block j = Ad^j Bd_i: block (k, i) of Su at step k + j
    response_.assign(n_feet, MatC());
    for (const Block& b : blocks_) {
      MatC& resp = response_[b.foot];
      if (resp.size()) continue;
      MatR Bc = MatR::Zero(13, b.size);
      const Vec3 r = positions.row(b.foot).transpose() - com;
      Bc.block<3, 3>(6, 0) = I_inv * skew(r);
      Bc(9, 0) = Bc(10, 1) = Bc(11, 2) = 1.0 / mass_;
      if (b.size == 6) Bc.block<3, 3>(6, 3) = I_inv;
      const MatR Bd = Bc * dt_ + (A * Bc) * (dt_ * dt_ / 2);
      resp.resize(13 * N_, b.size);
      for (int j = 0; j < N_; ++j) resp.middleRows(13 * j, 13).noalias() = Apow_[j] * Bd;
    }

    // --- prediction without inputs, and the weighted error ---
    free_.resize(13 * N_);
    for (int k = 1; k <= N_; ++k) free_.segment<13>(13 * (k - 1)).noalias() = Apow_[k] * x0;
    Vec q_err(13 * N_);
    for (int k = 0; k < N_; ++k)
      for (int r = 0; r < 13; ++r) q_err[13 * k + r] = q_[r] * (free_[13 * k + r] - x_ref(k, r));

    // --- H = Su' Q Su, g = Su' Q err: block (k, i) is non-zero from row 13 k on. Q repeats
    // the same 13 weights every step, so Q Su's block is the weighted response at any offset ---
    weighted_.assign(n_feet, MatC());
    for (int i = 0; i < n_feet; ++i)
      if (response_[i].size()) weighted_[i] = q_all_.asDiagonal() * response_[i];
    MatR H(nu, nu);
    Vec g(nu);
    const int nb = static_cast<int>(blocks_.size());
    for (int p = 0; p < nb; ++p) {
      const Block& bp = blocks_[p];
      const MatC& Rp = response_[bp.foot];
      const int rows_p = 13 * (N_ - bp.step);
      g.segment(bp.offset, bp.size).noalias() = Rp.topRows(rows_p).transpose().lazyProduct(q_err.tail(rows_p));
      for (int o = p; o < nb; ++o) {
        const Block& bo = blocks_[o];
        const int k0 = std::max(bp.step, bo.step), rows = 13 * (N_ - k0);
        // lazyProduct: at 3-6 columns, Eigen's blocked product costs more than its arithmetic
        H.block(bp.offset, bo.offset, bp.size, bo.size).noalias() =
            Rp.middleRows(13 * (k0 - bp.step), rows).transpose().lazyProduct(
                weighted_[bo.foot].middleRows(13 * (k0 - bo.step), rows));
        if (o != p) H.block(bo.offset, bp.offset, bo.size, bp.size) = H.block(bp.offset, bo.offset, bp.size, bo.size).transpose();
      }
    }
    // force regularisation around each step's gravity-compensating share
    const double weight = mass_ * 9.81;
    for (const Block& b : blocks_) {
      for (int e = 0; e < b.size; ++e) {
        const double rd = e >= 3 ? r_moment_ : r_force_;
        H(b.offset + e, b.offset + e) += rd;
        if (e == 2) g[b.offset + 2] -= rd * (weight / down[b.step]);
      }
    }

    // --- bounds and rows: the friction pyramid per block, the CoP and torsion rows per sole ---
    Vec lb = Vec::Constant(nu, -kBig), ub = Vec::Constant(nu, kBig);
    int n_flat = 0;
    for (const Block& b : blocks_) {
      lb[b.offset + 2] = fz_min;
      ub[b.offset + 2] = fz_max;
      n_flat += b.size == 6;
    }
    MatR G = MatR::Zero(4 * nb + 6 * n_flat, nu);
    int sole = 0;
    for (int p = 0; p < nb; ++p) {
      const Block& b = blocks_[p];
      const int o = b.offset;
      for (int j = 0; j < 4; ++j) {
        G(4 * p + j, o + (j < 2 ? 0 : 1)) = (j % 2 == 0) ? 1.0 : -1.0;
        G(4 * p + j, o + 2) = -mu;
      }
      if (b.size != 6) continue;
      const int r = 4 * nb + 6 * sole++;
      const double cy = std::cos(yaws[b.foot]), sy = std::sin(yaws[b.foot]);
      const double ex[3] = {cy, sy, 0.0}, ey[3] = {-sy, cy, 0.0};
      const double bounds[4] = {heel, toe, half_width, half_width};
      for (int j = 0; j < 4; ++j) {
        G(r + j, o + 2) = -bounds[j];
        const double* axis = j < 2 ? ey : ex;
        const double sign = (j % 2 == 0) ? 1.0 : -1.0;
        for (int e = 0; e < 3; ++e) G(r + j, o + 3 + e) = sign * axis[e];
      }
      G(r + 4, o + 5) = 1.0;
      G(r + 4, o + 2) = -mu_z;
      G(r + 5, o + 5) = -1.0;
      G(r + 5, o + 2) = -mu_z;
    }

    // --- warm start: the last plan shifted by one step, else half the weight on each foot ---
    py::object init = py::none();
    if (has_warm_ && warm_.rows() == N_ && warm_.cols() == 6 * n_feet) {
      Vec x = Vec::Zero(nu);
      for (const Block& b : blocks_) {
        const int k1 = std::min(b.step + 1, N_ - 1);
        if (b.step + 1 < N_ && warm_down_(k1, b.foot))
          for (int e = 0; e < b.size; ++e) x[b.offset + e] = warm_(k1, 6 * b.foot + e);
        else
          x[b.offset + 2] = weight / 2;
      }
      init = py::cast(x);
    }
    schedule_ = BoolMatR(N_, n_feet);
    for (int k = 0; k < N_; ++k)
      for (int i = 0; i < n_feet; ++i) schedule_(k, i) = sched(k, i);
    return py::make_tuple(nu, H, g, G, lb, ub, init);
  }

  // After a solve U of the last build: keeps it as the next warm start and returns the plans,
  // (N, 3 n_feet) forces and moments (zero for feet not down and for point feet's moments), and
  // the predicted states (N, 13).
  py::tuple finish(const Vec& U) {
    if (U.size() != nu_ || nu_ == 0) throw std::invalid_argument("MPCCore.finish: U does not match the last build");
    warm_ = MatR::Zero(N_, 6 * n_feet_);
    for (const Block& b : blocks_)
      for (int e = 0; e < b.size; ++e) warm_(b.step, 6 * b.foot + e) = U[b.offset + e];
    warm_down_ = schedule_;
    has_warm_ = true;
    MatR forces(N_, 3 * n_feet_), moments(N_, 3 * n_feet_);
    for (int i = 0; i < n_feet_; ++i) {
      forces.middleCols(3 * i, 3) = warm_.middleCols(6 * i, 3);
      moments.middleCols(3 * i, 3) = warm_.middleCols(6 * i + 3, 3);
    }
    Vec X = free_;
    for (const Block& b : blocks_)
      X.tail(13 * (N_ - b.step)).noalias() +=
          response_[b.foot].topRows(13 * (N_ - b.step)) * U.segment(b.offset, b.size);
    MatR predicted = Eigen::Map<MatR>(X.data(), N_, 13);
    return py::make_tuple(forces, moments, predicted);
  }

 private:
  double mass_;
  int N_;
  double dt_;
  Vec q_, q_all_;          // the 13 state weights of a step, and repeated over the horizon
  double r_force_, r_moment_;
  int n_feet_ = 0, nu_ = 0;
  std::vector<Block> blocks_;
  std::vector<Mat13> Apow_;
  std::vector<MatC> response_, weighted_;   // per foot: Ad^j Bd stacked over j, and Q times it
  Vec free_;
  BoolMatR schedule_, warm_down_;   // the last build's schedule, and the last plan's
  MatR warm_;          // the last plan, (N, 6 n_feet): per foot 3 forces then 3 moments
  bool has_warm_ = false;
};

PYBIND11_MODULE(_mpc_core, m) {
  m.doc() = "The centroidal MPC's condensed QP (ConvexMPC.solve's matrices and plans) in C++";
  py::class_<MPCCore>(m, "MPCCore")
      .def(py::init<double, int, double, const Vec&, double, double>())
      .def("reset", &MPCCore::reset)
      .def("build", &MPCCore::build)
      .def("finish", &MPCCore::finish);
}
