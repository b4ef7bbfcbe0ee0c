// A batch of servo-held physics steps in C++: what Simulator.step_servo (simulator.py) does for
// one env, and then what the env reads back (Simulator.state, the feet's sites, the bad ground
// contacts), for K envs of one robot in one call. That Python stays the reference: servo_batch.py
// runs it where this core is not built, and tests/test_servo_batch.py holds the two to the same
// bits. On the direct LittleDog env the per-env Python around MuJoCo's steps (the step call
// itself, the state's copies and views, the contact scans) cost about a third of a policy step.
//
// Each env is its own Simulator's mjModel and mjData, passed by address (their Python objects'
// _address; the Simulators keep them alive). Per env, as Simulator._servo_law: the servo gains
// into the actuators' bias (force = ctrl - kp q - kd dq), ctrl, nstep - 1 mj_steps with the
// sensors off and one with them on (Simulator._mj_step), then the outputs' row k.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <mujoco/mujoco.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

template <typename T>
using Array = py::array_t<T, py::array::c_style | py::array::forcecast>;

void check_size(const py::array& a, py::ssize_t rows, py::ssize_t cols, const char* what) {
  if (a.ndim() < 1 || a.shape(0) != rows || a.size() != rows * cols)
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(rows) + " x " +
                                std::to_string(cols) + " values");
}

// an input: (rows x cols) values, converted to C-ordered T where they are not
template <typename T>
const T* input(const Array<T>& a, py::ssize_t rows, py::ssize_t cols, const char* what) {
  check_size(a, rows, cols, what);
  return a.data();
}

// an output: written in place, so it must be the caller's own C-ordered array of T (a converted
// copy would take the values and drop them)
template <typename T>
T* output(py::array& a, py::ssize_t rows, py::ssize_t cols, const char* what) {
  if (!a.dtype().is(py::dtype::of<T>()) || !(a.flags() & py::array::c_style) || !a.writeable())
    throw std::invalid_argument(std::string(what) + ": expected a writeable C-ordered array of " +
                                std::string(py::str(py::dtype::of<T>())));
  check_size(a, rows, cols, what);
  return static_cast<T*>(a.mutable_data());
}

class ServoBatch {
 public:
  // foot_sites: the feet's site ids; foot_of_geom: geom id -> foot index, -1 for none (ngeom + 1
  // entries, as Simulator._foot_of_geom); is_ground (ngeom); bad_pair (ngeom x ngeom: a ground
  // contact of a geom not allowed there); pyramidal: the model's friction cone.
  ServoBatch(std::vector<int> foot_sites, std::vector<int> foot_of_geom, std::vector<uint8_t> is_ground,
             std::vector<uint8_t> bad_pair, bool pyramidal)
      : foot_sites_(std::move(foot_sites)),
        foot_of_geom_(std::move(foot_of_geom)),
        is_ground_(std::move(is_ground)),
        bad_pair_(std::move(bad_pair)),
        pyramidal_(pyramidal) {
    ngeom_ = static_cast<int>(is_ground_.size());
    if (static_cast<int>(foot_of_geom_.size()) != ngeom_ + 1 ||
        static_cast<int>(bad_pair_.size()) != ngeom_ * ngeom_)
      throw std::invalid_argument("ServoBatch: foot_of_geom needs ngeom + 1 entries, bad_pair ngeom^2");
  }

  // Hold ctrl (= kp q*) with gains kp, kd for nstep physics steps in env k of (models, datas),
  // then write row k of every output.
  void step(Array<int64_t> models, Array<int64_t> datas, Array<double> ctrl, Array<double> kp, Array<double> kd,
            int nstep, py::array qpos, py::array qvel, py::array sensordata, py::array tau, py::array feet,
            py::array contact, py::array force, py::array bad, py::array time) {
    const py::ssize_t K = models.size();
    if (datas.size() != K) throw std::invalid_argument("ServoBatch.step: one data per model");
    if (K == 0) return;
    if (nstep < 1) throw std::invalid_argument("ServoBatch.step: nstep must be >= 1");
    const mjModel* m0 = reinterpret_cast<const mjModel*>(models.data()[0]);
    const int nu = m0->nu, nq = m0->nq, nv = m0->nv, ns = m0->nsensordata;
    const int nf = static_cast<int>(foot_sites_.size());
    if (m0->ngeom != ngeom_) throw std::invalid_argument("ServoBatch.step: the model has another geom count");
    for (int site : foot_sites_)
      if (site < 0 || site >= m0->nsite) throw std::invalid_argument("ServoBatch.step: a foot site id out of range");
    const double* c = input(ctrl, K, nu, "ctrl");
    const double* p = input(kp, K, nu, "kp");
    const double* d = input(kd, K, nu, "kd");
    double* out_qpos = output<double>(qpos, K, nq, "qpos");
    double* out_qvel = output<double>(qvel, K, nv, "qvel");
    double* out_sens = output<double>(sensordata, K, ns, "sensordata");
    double* out_tau = output<double>(tau, K, nu, "tau");
    double* out_feet = output<double>(feet, K, 3 * nf, "feet");
    bool* out_contact = output<bool>(contact, K, nf, "contact");
    double* out_force = output<double>(force, K, nf, "force");
    int64_t* out_bad = output<int64_t>(bad, K, 1, "bad");
    double* out_time = output<double>(time, K, 1, "time");
    for (py::ssize_t k = 0; k < K; ++k) {
      const mjModel* mk = reinterpret_cast<const mjModel*>(models.data()[k]);
      if (mk->nu != nu || mk->nq != nq || mk->nv != nv || mk->nsensordata != ns || mk->ngeom != ngeom_)
        throw std::invalid_argument("ServoBatch.step: the envs' models differ in size");
    }
    py::gil_scoped_release release;     // no Python object is touched below
    for (py::ssize_t k = 0; k < K; ++k) {
      mjModel* m = reinterpret_cast<mjModel*>(models.data()[k]);
      mjData* data = reinterpret_cast<mjData*>(datas.data()[k]);
      for (int i = 0; i < nu; ++i) {
        m->actuator_biasprm[i * mjNBIAS + 1] = -p[k * nu + i];
        m->actuator_biasprm[i * mjNBIAS + 2] = -d[k * nu + i];
        data->ctrl[i] = c[k * nu + i];
      }
      if (nstep > 1) {
        const int flags = m->opt.disableflags;
        m->opt.disableflags = flags | mjDSBL_SENSOR;
        for (int s = 0; s < nstep - 1; ++s) mj_step(m, data);
        m->opt.disableflags = flags;
      }
      mj_step(m, data);
      read(m, data, out_qpos + k * nq, out_qvel + k * nv, out_sens + k * ns, out_tau + k * nu,
           out_feet + k * 3 * nf, out_contact + k * nf, out_force + k * nf, out_bad + k, out_time + k);
    }
  }

 private:
  // Simulator.state's fields, the feet's sites and Simulator.bad_contact_count, in their order
  void read(const mjModel* m, const mjData* d, double* qpos, double* qvel, double* sens, double* tau,
            double* feet, bool* contact, double* force, int64_t* bad, double* time) const {
    for (int i = 0; i < m->nq; ++i) qpos[i] = d->qpos[i];
    for (int i = 0; i < m->nv; ++i) qvel[i] = d->qvel[i];
    for (int i = 0; i < m->nsensordata; ++i) sens[i] = d->sensordata[i];
    for (int i = 0; i < m->nu; ++i) tau[i] = d->actuator_force[i];
    const int nf = static_cast<int>(foot_sites_.size());
    for (int f = 0; f < nf; ++f) {
      for (int a = 0; a < 3; ++a) feet[3 * f + a] = d->site_xpos[3 * foot_sites_[f] + a];
      contact[f] = false;
      force[f] = 0.0;
    }
    // Simulator.foot_contacts: a foot touches when one of its contacts is with the ground; its
    // normal force sums the contact's pyramid edges (elliptic cones: the first row). The sums
    // run in the Python's order, so they give its bits.
    int64_t nbad = 0;
    for (int i = 0; i < d->ncon; ++i) {
      const mjContact& con = d->contact[i];
      const int g1 = con.geom[0], g2 = con.geom[1];
      nbad += bad_pair_[g1 * ngeom_ + g2];
      const int other = is_ground_[g1] ? g2 : (is_ground_[g2] ? g1 : -1);
      const int foot = foot_of_geom_[other < 0 ? ngeom_ : other];
      if (foot < 0) continue;
      contact[foot] = true;
      const int adr = con.efc_address;
      if (adr < 0) continue;
      if (pyramidal_) {
        double sum = 0.0;
        for (int j = 0; j < 2 * (con.dim - 1); ++j) sum += d->efc_force[adr + j];
        force[foot] += sum;
      } else {
        force[foot] += d->efc_force[adr];
      }
    }
    *bad = nbad;
    *time = d->time;
  }

  std::vector<int> foot_sites_, foot_of_geom_;
  std::vector<uint8_t> is_ground_, bad_pair_;
  bool pyramidal_;
  int ngeom_;
};

}  // namespace

PYBIND11_MODULE(_servo_core, m) {
  m.doc() = "Servo-held MuJoCo steps for a batch of envs and their readback (Simulator.step_servo + state)";
  py::class_<ServoBatch>(m, "ServoBatch")
      .def(py::init<std::vector<int>, std::vector<int>, std::vector<uint8_t>, std::vector<uint8_t>, bool>())
      .def("step", &ServoBatch::step);
}
