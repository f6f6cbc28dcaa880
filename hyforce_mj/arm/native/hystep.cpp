// Compiled physics step of the arm plant: the same operations as hyforce_mj/arm/osc.py
// (OSC.prepare, OSC.compute, OSC.torque_into, cone_force) and hyforce_mj/arm/loop.py
// (PythonLoop.step, with and without a moving held reference), in the same order, with
// Pinocchio's C++ algorithms instead of its Python bindings and the OSC's small dense algebra
// in fixed-size Eigen products (6 x nv, unrolled for nv = 6 and 7) and an inlined 6 x 6
// Cholesky instead of osc.py's mju_* calls: the same sums in another order, equal to the
// Python reference to rounding (tests/test_arm_native.py), ~3x cheaper than one call per
// product. SI units (m, rad, N, N*m, s).
//
// Built on first use by hyforce_mj/arm/native/library.py against the installed MuJoCo and
// Pinocchio headers; called through ctypes once per control period (n physics steps).
// The Python implementation stays the reference: tests/test_arm_native.py holds the two to
// rounding on M^-1, h, J and on whole runs.
// One file over 400 lines on purpose: one translation unit (the Pinocchio/Boost headers cost
// ~35 s per unit to compile), so the step, its kinematics and the C API stay together.

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <new>
#include <string>
#include <vector>

#include <mujoco/mujoco.h>

#include "hystep.h"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/spatial.hpp>

namespace hy {

// Joint collection of the supported arms: revolute joints about x, y or z (Mimic is required by
// Pinocchio's Model/Data code paths). A small variant compiles in ~30 s instead of ~80 s.
template<typename _Scalar, int _Options>
struct Joints {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pinocchio::JointModelMimicTpl<Scalar, Options, ::hy::Joints> JointModelMimic;
  typedef pinocchio::JointDataMimicTpl<Scalar, Options, ::hy::Joints> JointDataMimic;
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ,
                         boost::recursive_wrapper<JointModelMimic>> JointModelVariant;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ,
                         boost::recursive_wrapper<JointDataMimic>> JointDataVariant;
};

typedef pinocchio::ModelTpl<double, 0, Joints> Model;
typedef pinocchio::DataTpl<double, 0, Joints> Data;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Matrix6x;
typedef Eigen::Map<Eigen::VectorXd> VMap;
typedef Eigen::Matrix<double, 3, 3, Eigen::RowMajor> Matrix3r;

// Field indices and offsets of the config and output vectors, from hystep.h's lists.
enum ConfigField {
#define HY_X(name, size) C_##name,
  HY_CONFIG_FIELDS(HY_X)
#undef HY_X
  C_COUNT
};
enum OutField {
#define HY_X(name, size) O_##name,
  HY_OUT_FIELDS(HY_X)
#undef HY_X
  O_COUNT
};

// Offsets of every field (and the total size at [count]) for NJ joints and NV dofs, one
// function per field list.
#define HY_OFF(name, size) off[i++] = o, o += (size);
#define HY_OFFSETS(fn, LIST)                      \
  static void fn(int NJ, int NV, int* off) {      \
    int o = 0, i = 0;                             \
    LIST(HY_OFF)                                  \
    off[i] = o;                                   \
    (void)NJ, (void)NV;                           \
  }
HY_OFFSETS(config_offsets, HY_CONFIG_FIELDS)
HY_OFFSETS(out_offsets, HY_OUT_FIELDS)
#undef HY_OFFSETS
#undef HY_OFF

#define HY_STR(name, size) #name "=" #size ";"
static const char kLayout[] = "config:" HY_CONFIG_FIELDS(HY_STR) "|out:" HY_OUT_FIELDS(HY_STR);
#undef HY_STR

// pinocchio::log3(R) with its singular branch (theta near pi) evaluated only where it is taken:
// Pinocchio's log3 computes the three near-pi axes on every call and selects afterwards; away
// from pi this is the same arithmetic (renormalised R, acos, theta / sin theta or its Taylor
// series), so the same bits, at a third of the cost.
static inline Eigen::Vector3d log3_fast(const Eigen::Matrix3d& R) {
  typedef Eigen::Matrix3d M3;
  static const double prec = pinocchio::TaylorSeriesExpansion<double>::precision<2>();
  static const double eps = Eigen::NumTraits<double>::epsilon();
  const M3 Rn = pinocchio::renormalize_rotation_matrix(R);
  const double tr = Rn.trace();
  const double cos_value = (tr - 1.0) / 2.0;
  if (!(cos_value >= -1.0 + prec)) return pinocchio::log3(R);  // near pi (or NaN): Pinocchio's
  double theta;
  if (tr <= 3.0 - prec) {
    theta = tr >= -1.0 + prec ? std::acos(cos_value)
                              : pinocchio::PI<double>() -
                                    std::sqrt(2.0 * (1.0 - cos_value) + eps * eps);
  } else {
    theta = std::sqrt(2.0 * (1.0 - cos_value) + eps * eps);
  }
  Eigen::Vector3d a;
  pinocchio::unSkew(Rn, a);
  const double n2 = a.squaredNorm();
  const double t = theta >= prec ? theta / std::sin(theta) : 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0;
  return t * a;
}

// In-place Cholesky of the symmetric 6 x 6 a = L L^T (L in the lower triangle, row-major),
// mju_cholFactor's algorithm with mindiag 0 (a negative pivot is set to 0, then 1/0 propagates
// as there), without a call per row; dinv: the reciprocals 1/L_jj for the solves.
static inline void chol6(double* a, double* dinv) {
  for (int j = 0; j < 6; ++j) {
    double t = a[7 * j];
    for (int k = 0; k < j; ++k) t -= a[6 * j + k] * a[6 * j + k];
    if (t < 0.0) t = 0.0;
    a[7 * j] = std::sqrt(t);
    const double inv = dinv[j] = 1.0 / a[7 * j];
    for (int i = j + 1; i < 6; ++i) {
      double e = a[6 * i + j];
      for (int k = 0; k < j; ++k) e -= a[6 * i + k] * a[6 * j + k];
      a[6 * i + j] = e * inv;
    }
  }
}

// res = (L L^T)^-1 b from chol6's factor (mju_cholSolve's two substitutions, multiplying by
// the reciprocal pivots instead of dividing).
static inline void chol6_solve(double* res, const double* a, const double* dinv,
                               const double* b) {
  double y[6];
  for (int i = 0; i < 6; ++i) {
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= a[6 * i + k] * y[k];
    y[i] = s * dinv[i];
  }
  for (int i = 5; i >= 0; --i) {
    double s = y[i];
    for (int k = i + 1; k < 6; ++k) s -= a[6 * k + i] * res[k];
    res[i] = s * dinv[i];
  }
}

// osc.cone_force: MuJoCo's elliptic-cone force when jar = w - q f_n (see osc.py); returns f_n,
// writes the friction rows to f1, f2. The same arithmetic in the same order.
static double cone_force(double wn, double w1, double w2, double qn, double q1, double q2,
                         double rn, double rt, double mur, double muf, double* f1, double* f2) {
  *f1 = *f2 = 0.0;
  double t = muf * std::sqrt(w1 * w1 + w2 * w2);
  double n = mur * wn;
  if (n >= mur * t || (t <= 0.0 && n >= 0.0)) return 0.0;
  double fn = -wn / (rn - qn);
  const double jn = wn - qn * fn;
  double j1 = w1 - q1 * fn, j2 = w2 - q2 * fn;
  t = muf * std::sqrt(j1 * j1 + j2 * j2);
  n = mur * jn;
  if (mur * n + t <= 0.0 || (t <= 0.0 && n < 0.0)) {
    *f1 = -j1 / rt;
    *f2 = -j2 / rt;
    return fn;
  }
  const double alpha = (1.0 + mur * mur) * rn - qn;
  const double m2 = muf * muf;
  const double a = alpha * alpha - m2 * (q1 * q1 + q2 * q2);
  const double h = alpha * wn + m2 * (w1 * q1 + w2 * q2);
  const double c = wn * wn - m2 * (w1 * w1 + w2 * w2);
  const double disc = h * h - a * c;
  const double s = std::sqrt(disc > 0.0 ? disc : 0.0);
  fn = h <= 0.0 ? (s - h) / a : -c / (h + s);
  if (!(fn > 0.0)) return 0.0;
  j1 = w1 - q1 * fn;
  j2 = w2 - q2 * fn;
  const double k = fn * muf / std::sqrt(j1 * j1 + j2 * j2);
  *f1 = -k * j1;
  *f2 = -k * j2;
  return fn;
}

thread_local const mjModel* captured_m = nullptr;
thread_local mjData* captured_d = nullptr;
// The capture window (hy_capture_begin .. hy_capture_end): mjcb_passive is hy_capture for every
// thread; only the capturing thread records, the others wait in hy_capture until it closes.
thread_local bool capturing_here = false;
std::mutex window_mu;
std::condition_variable window_cv;
bool window_open = false;
int window_waiting = 0;
// A waiter gives up after this long (a thread holding the GIL while MuJoCo steps would
// otherwise block the capturing thread's restore): that one step then misses its callback.
constexpr std::chrono::seconds kWindowWait(10);

struct Step {
  const mjModel* m;
  mjData* d;
  int nv;
  Model pm;
  Data* pd = nullptr;
  pinocchio::FrameIndex fid = 0;
  bool shaped = true, redundant = false, drift_on = false, fresh = false;
  bool friction = false, moving = false;  // condim-3 contact; the held reference moves
  int dim = 1;                            // the contact's rows
  double ff[3] = {0, 0, 0};               // held feed-forward a_ref + dh v_ref [m/s^2]
  std::vector<double> jt;                 // friction rows of the contact Jacobian (2 x nv)
  double aref_t[2] = {0, 0}, g0_t[2] = {0, 0}, gu_t[2] = {0, 0}, bt[12], ft[2] = {0, 0};
  double r_t = 0, mu_r = 0, mu_f = 0;
  double kq = 0, dq = 0;
  double e6[6], e6m[6], p_t[9], gain[72];
  double p_ref[3], r_ref[9], normal[3], plate_point[3], np_min = 0, tip_radius = 0;
  std::vector<double> q_post, lim, q, v, y, zero, jac, minv, jm, jc, mjc, base, tau_u, tau_s;
  double jdv[6], z[12], rot[9], c0[6], lam[36], dinv[6], x0[6], x1[6], b[6];
  Matrix6x J;
  bool contact = false, other = false;
  int c_row = 0;
  double aref = 0, r_c = 0, g0 = 0, gu = 0, denom = 0;
  double* F[O_COUNT] = {};  // the output fields (pointers into Python's buffer)

  // The Pinocchio terms at (q, v): forward kinematics (v, a = 0), joint Jacobians, the tip
  // Jacobian (row-major 6 x nv), its classical drift (6), rotation (row-major 3 x 3) and
  // position (3), M^-1 (row-major; the upper triangle is computed, mirrored as the Python
  // binding does). Overwrites J and Pinocchio's data.
  void kinematics(const double* qp, const double* vp, double* jac_rm, double* jdv6,
                  double* rot9, double* p3, double* minv_rm) {
    const int n = nv;
    Eigen::Map<const Eigen::VectorXd> qm(qp, n), vm(vp, n);
    VMap zm(zero.data(), n);
    pinocchio::forwardKinematics(pm, *pd, qm, vm, zm);
    pinocchio::computeJointJacobians(pm, *pd);
    J.setZero();
    pinocchio::getFrameJacobian(pm, *pd, fid, pinocchio::LOCAL_WORLD_ALIGNED, J);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < n; ++c) jac_rm[r * n + c] = J(r, c);
    const pinocchio::Motion a =
        pinocchio::getFrameClassicalAcceleration(pm, *pd, fid, pinocchio::LOCAL_WORLD_ALIGNED);
    for (int i = 0; i < 3; ++i) {
      jdv6[i] = a.linear()[i];
      jdv6[3 + i] = a.angular()[i];
    }
    const pinocchio::SE3& omf = pinocchio::updateFramePlacement(pm, *pd, fid);
    for (int i = 0; i < 3; ++i) {
      p3[i] = omf.translation()[i];
      for (int j = 0; j < 3; ++j) rot9[3 * i + j] = omf.rotation()(i, j);
    }
    pinocchio::computeMinverse(pm, *pd, qm);
    for (int r = 0; r < n; ++r)
      for (int c = r; c < n; ++c) minv_rm[r * n + c] = minv_rm[c * n + r] = pd->Minv(r, c);
  }

  // OSC.prepare: Pinocchio terms at MuJoCo's (q, v) and the contact row (after mj_step1).
  void prepare() {
    const int n = nv;
    std::memcpy(q.data(), d->qpos, sizeof(double) * n);
    std::memcpy(v.data(), d->qvel, sizeof(double) * n);
    kinematics(q.data(), v.data(), jac.data(), jdv, rot, F[O_p], minv.data());
    double* twist = F[O_twist];
    Eigen::Map<Eigen::Matrix<double, 6, 1>>(twist).noalias() = J * VMap(v.data(), n);
    const double* p = F[O_p];
    F[O_x1][0] = tip_radius - (normal[0] * (p[0] - plate_point[0]) +
                               normal[1] * (p[1] - plate_point[1]) +
                               normal[2] * (p[2] - plate_point[2]));
    F[O_x2][0] = e6[0] * twist[0] + e6[1] * twist[1] + e6[2] * twist[2];
    fresh = false;
    const int nefc = d->nefc;
    contact = d->ncon > 0 && nefc > 0;
    other = nefc > (contact ? dim : 0);
    if (contact) {
      const int i = c_row = other ? d->contact[0].efc_address : nefc - dim;
      std::memcpy(jc.data(), d->efc_J + static_cast<size_t>(i) * n, sizeof(double) * n);
      aref = d->efc_aref[i];
      r_c = d->efc_R[i];
      if (friction) {
        std::memcpy(jt.data(), d->efc_J + static_cast<size_t>(i + 1) * n,
                    sizeof(double) * 2 * n);
        aref_t[0] = d->efc_aref[i + 1];
        aref_t[1] = d->efc_aref[i + 2];
        r_t = d->efc_R[i + 1];
        mu_r = d->contact[0].mu;
        mu_f = d->contact[0].friction[0];
      }
    }
    F[O_contact][0] = contact ? 1.0 : 0.0;
    F[O_aref][0] = aref;
    if (friction) {
      F[O_r_n][0] = r_c;
      F[O_aref_t][0] = aref_t[0];
      F[O_aref_t][1] = aref_t[1];
      F[O_r_t][0] = r_t;
      F[O_mu_r][0] = mu_r;
      F[O_mu_f][0] = mu_f;
    }
  }

  // OSC.set_held: the current state's held position and feed-forward.
  void set_held(const double* held) {
    std::memcpy(p_ref, held, sizeof(double) * 3);
    std::memcpy(ff, held + 3, sizeof(double) * 3);
    moving = true;
    fresh = false;
  }

  // OSC._compute's algebra at nv = N (Eigen::Dynamic: any nv), h (+ M y) given:
  //   c0 = K z (+ ff) - Jdot v (- J y),  Lambda^-1 = J M^-1 J^T = L L^T,
  //   x0 = Lambda c0, base = J^T x0 + h, tau_u = J^T x1 (x1 = Lambda e6m, shaped) or J^T e6,
  //   and at a contact row jc: b = J M^-1 jc, g0 = b.x0 (+ jc.y), gu, denom (osc.py).
  template <int N>
  void algebra(const double* hy) {
    typedef Eigen::Matrix<double, 6, N, Eigen::RowMajor> M6N;
    typedef Eigen::Matrix<double, N, N, Eigen::RowMajor> MNN;
    typedef Eigen::Matrix<double, N, 1> VN;
    typedef Eigen::Matrix<double, 6, 1> V6;
    typedef Eigen::Matrix<double, 6, 6, Eigen::RowMajor> M66;
    const int n = nv;
    const Eigen::Map<const M6N> Jm(jac.data(), 6, n);
    const Eigen::Map<const MNN> Mi(minv.data(), n, n);
    Eigen::Map<M6N> JM(jm.data(), 6, n);
    Eigen::Map<V6> c(c0), X0(x0), X1(x1);
    const Eigen::Map<const VN> Y(y.data(), n), Jc(jc.data(), n), H(hy, n);
    const Eigen::Map<const V6> E6(e6);
    c.noalias() = Eigen::Map<const Eigen::Matrix<double, 6, 12, Eigen::RowMajor>>(gain) *
                  Eigen::Map<const Eigen::Matrix<double, 12, 1>>(z);
    if (moving)
      for (int i = 0; i < 3; ++i) c0[i] += ff[i];
    c -= Eigen::Map<const V6>(jdv);
    if (redundant) c.noalias() -= Jm * Y;
    JM.noalias() = Jm * Mi;
    Eigen::Map<M66>(lam).noalias() = JM * Jm.transpose();
    chol6(lam, dinv);
    chol6_solve(x0, lam, dinv, c0);
    Eigen::Map<VN> Base(base.data(), n), Tu(tau_u.data(), n);
    Base.noalias() = Jm.transpose() * X0;
    Base += H;
    if (shaped) {
      chol6_solve(x1, lam, dinv, e6m);
      Tu.noalias() = Jm.transpose() * X1;
    } else {
      Tu.noalias() = Jm.transpose() * E6;
    }
    if (!contact) return;
    Eigen::Map<V6> B(b);
    B.noalias() = JM * Jc;
    const double g = B.dot(X0);
    g0 = redundant ? g + Jc.dot(Y) : g;
    if (shaped) {
      gu = B.dot(X1);
      Eigen::Map<VN>(tau_s.data(), n) = Tu + Jc;
      denom = r_c - gu;
      if (friction) {
        for (int r = 0; r < 2; ++r) {
          Eigen::Map<V6> Br(bt + 6 * r);
          const Eigen::Map<const VN> Jr(jt.data() + static_cast<size_t>(r) * n, n);
          Br.noalias() = JM * Jr;
          const double gr = Br.dot(X0);
          g0_t[r] = redundant ? gr + Jr.dot(Y) : gr;
          gu_t[r] = Br.dot(X1);
        }
      }
    } else {
      gu = B.dot(E6);
      Eigen::Map<VN> Mjc(mjc.data(), n);
      Mjc.noalias() = Mi * Jc;
      denom = Mjc.dot(Jc) + r_c;
    }
  }

  // OSC._compute: base, tau_u, tau_s and g0, gu, denom.
  void compute() {
    const int n = nv;
    VMap qm(q.data(), n), vm(v.data(), n), ym(y.data(), n);
    const double* hy;
    if (redundant) {
      for (int i = 0; i < n; ++i) y[i] = kq * (q_post[i] - q[i]) - dq * v[i];
      hy = pinocchio::rnea(pm, *pd, qm, vm, ym).data();  // h + M y
    } else {
      hy = pinocchio::nonLinearEffects(pm, *pd, qm, vm).data();
    }
    double* ep = z;
    double* er = z + 3;
    std::memcpy(z + 6, F[O_twist], sizeof(double) * 6);
    for (int i = 0; i < 3; ++i) ep[i] = F[O_p][i] - p_ref[i];
    const Eigen::Matrix3d re =
        Eigen::Map<const Matrix3r>(rot) * Eigen::Map<const Matrix3r>(r_ref).transpose();
    const Eigen::Vector3d w = log3_fast(re);
    er[0] = w[0], er[1] = w[1], er[2] = w[2];
    if (n == 7) algebra<7>(hy);
    else if (n == 6) algebra<6>(hy);
    else algebra<Eigen::Dynamic>(hy);
    F[O_g0][0] = g0;
    F[O_gu][0] = gu;
    F[O_denom][0] = denom;
    if (friction) {
      F[O_g0_t][0] = g0_t[0];
      F[O_g0_t][1] = g0_t[1];
      F[O_gu_t][0] = gu_t[0];
      F[O_gu_t][1] = gu_t[1];
    }
    if (drift_on) {
      double et[3];
      for (int i = 0; i < 3; ++i)
        et[i] = p_t[3 * i] * ep[0] + p_t[3 * i + 1] * ep[1] + p_t[3 * i + 2] * ep[2];
      const double dt = std::sqrt(et[0] * et[0] + et[1] * et[1] + et[2] * et[2]);
      const double dr = std::sqrt(er[0] * er[0] + er[1] * er[1] + er[2] * er[2]);
      if (dt > F[O_drift_t][0]) F[O_drift_t][0] = dt;
      if (dr > F[O_drift_r][0]) F[O_drift_r][0] = dr;
    }
    fresh = true;
  }

  // OSC.torque_into: joint torques for command u into qfrc_applied; returns the predicted f.
  double torque(double u) {
    if (!fresh) compute();
    double* qfrc = d->qfrc_applied;
    const double* bs = base.data();
    const double* tu = tau_u.data();
    for (int i = 0; i < nv; ++i) qfrc[i] = bs[i] + u * tu[i];
    if (!contact) return 0.0;
    if (friction) {
      const double f = cone_force(g0 + gu * u - aref, g0_t[0] + gu_t[0] * u - aref_t[0],
                                  g0_t[1] + gu_t[1] * u - aref_t[1], gu, gu_t[0], gu_t[1], r_c,
                                  r_t, mu_r, mu_f, &ft[0], &ft[1]);
      if (f != 0.0) {
        mju_addToScl(qfrc, tau_s.data(), -f, nv);
        mju_addToScl(qfrc, jt.data(), -ft[0], nv);
        mju_addToScl(qfrc, jt.data() + nv, -ft[1], nv);
      }
      return f;
    }
    const double fr = (aref - g0 - gu * u) / denom;
    const double f = fr > 0.0 ? fr : 0.0;  // Python's max(0.0, fr), NaN -> 0
    if (shaped && f != 0.0)
      for (int i = 0; i < nv; ++i) qfrc[i] += -f * tau_s[i];
    return f;
  }

  // PythonLoop.step: n physics steps under command u (held: the moving reference of each next
  // state, n x 6, or null). Returns 0, or 1 if the arm diverged.
  int step(double u, int n, const double* held) {
    double* qfrc = d->qfrc_applied;
    double* peak = F[O_peak];
    for (int k = 0; k < n; ++k) {
      const double f = torque(u);
      double worst = -1.0;
      for (int i = 0; i < nv; ++i) {
        const double r = std::fabs(qfrc[i]) / lim[i];
        if (r > peak[i] || std::isnan(r)) peak[i] = r;  // np.maximum: NaN propagates
        if (r > worst) worst = r;
      }
      if (worst > 1.0) {
        F[O_saturated][0] += 1.0;
        for (int i = 0; i < nv; ++i)
          qfrc[i] = qfrc[i] < -lim[i] ? -lim[i] : (qfrc[i] > lim[i] ? lim[i] : qfrc[i]);
      }
      if (other) F[O_other][0] += 1.0;
      mj_step2(m, d);
      if (contact && d->ncon) {
        const double fa = d->efc_force[c_row];
        F[O_f_applied][0] = fa;
        if (std::fabs(fa - f) > F[O_f_err][0]) F[O_f_err][0] = std::fabs(fa - f);
        if (friction) {
          double* fta = F[O_ft_applied];
          fta[0] = d->efc_force[c_row + 1];
          fta[1] = d->efc_force[c_row + 2];
          const double e0 = std::fabs(fta[0] - ft[0]), e1 = std::fabs(fta[1] - ft[1]);
          const double e = e0 > e1 ? e0 : e1;  // Python's max(e0, e1)
          if (e > F[O_ft_err][0]) F[O_ft_err][0] = e;
        }
      } else {
        F[O_f_applied][0] = 0.0;
        F[O_ft_applied][0] = F[O_ft_applied][1] = 0.0;
      }
      mj_step1(m, d);
      prepare();
      if (held) set_held(held + 6 * k);
      F[O_steps][0] += 1.0;
      const double n_p = mju_dot(normal, F[O_p], 3);
      const double x2 = mju_dot(e6, F[O_twist], 6);
      if (!(n_p >= np_min && std::isfinite(n_p) && std::isfinite(x2))) return 1;
      compute();
    }
    return 0;
  }
};

}  // namespace hy

extern "C" {

HY_API int hy_abi_version(void) { return HY_ABI_VERSION; }

HY_API const char* hy_layout(void) { return hy::kLayout; }

HY_API void hy_capture(const mjModel* m, mjData* d) {
  if (hy::capturing_here) {
    hy::captured_m = m;
    hy::captured_d = d;
    return;
  }
  {
    std::unique_lock<std::mutex> lock(hy::window_mu);
    ++hy::window_waiting;
    hy::window_cv.wait_for(lock, hy::kWindowWait, [] { return !hy::window_open; });
    --hy::window_waiting;
  }
  const mjfGeneric cb = mjcb_passive;  // restored before the window closed
  if (cb && cb != &hy_capture) cb(m, d);
}

HY_API void hy_capture_begin(void) {
  std::lock_guard<std::mutex> lock(hy::window_mu);
  hy::window_open = true;
  hy::capturing_here = true;
}

HY_API void hy_capture_end(void) {
  {
    std::lock_guard<std::mutex> lock(hy::window_mu);
    hy::window_open = false;
    hy::capturing_here = false;
  }
  hy::window_cv.notify_all();
}

HY_API int hy_capture_waiting(void) {
  std::lock_guard<std::mutex> lock(hy::window_mu);
  return hy::window_waiting;
}

// The config vector's fields: see HY_CONFIG_FIELDS in hystep.h.
HY_API void* hy_create(int nj, int nv, const double* config, double* out) {
  const mjModel* m = hy::captured_m;
  mjData* d = hy::captured_d;
  hy::captured_m = nullptr;
  hy::captured_d = nullptr;
  if (!m || !d || nj != nv || nv != m->nv || nj < 1) return nullptr;
  int coff[hy::C_COUNT + 1], ooff[hy::O_COUNT + 1];
  hy::config_offsets(nj, nv, coff);
  hy::out_offsets(nj, nv, ooff);
  auto cfg = [&](hy::ConfigField f) { return config + coff[f]; };
  hy::Step* s = nullptr;
  try {
    s = new hy::Step();
    s->m = m;
    s->d = d;
    for (int f = 0; f < hy::O_COUNT; ++f) s->F[f] = out + ooff[f];
    typedef hy::Joints<double, 0> JC;
    const double* parent = cfg(hy::C_parent);
    const double* axis = cfg(hy::C_axis);
    for (int i = 0; i < nj; ++i) {
      const double* P = cfg(hy::C_placement) + 12 * i;
      Eigen::Matrix3d R;
      R << P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8];
      const pinocchio::SE3 M(R, Eigen::Vector3d(P[9], P[10], P[11]));
      const std::string name = "j" + std::to_string(i + 1);
      const auto par = static_cast<pinocchio::JointIndex>(parent[i]);
      pinocchio::JointIndex id;
      if (axis[i] == 0) id = s->pm.addJoint(par, JC::JointModelRX(), M, name);
      else if (axis[i] == 1) id = s->pm.addJoint(par, JC::JointModelRY(), M, name);
      else if (axis[i] == 2) id = s->pm.addJoint(par, JC::JointModelRZ(), M, name);
      else { delete s; return nullptr; }
      const double* I = cfg(hy::C_inertia) + 13 * i;
      Eigen::Matrix3d S;
      S << I[4], I[5], I[6], I[7], I[8], I[9], I[10], I[11], I[12];
      s->pm.inertias[id] =
          pinocchio::Inertia(I[0], Eigen::Vector3d(I[1], I[2], I[3]), pinocchio::Symmetric3(S));
    }
    const double* g = cfg(hy::C_gravity);
    s->pm.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
    s->pm.gravity.angular(Eigen::Vector3d::Zero());
    {
      const double* P = cfg(hy::C_frame_placement);
      Eigen::Matrix3d R;
      R << P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8];
      const pinocchio::SE3 M(R, Eigen::Vector3d(P[9], P[10], P[11]));
      const auto par = static_cast<pinocchio::JointIndex>(cfg(hy::C_frame_parent)[0]);
      s->fid = s->pm.addFrame(pinocchio::Frame("tip", par, 0, M, pinocchio::OP_FRAME));
    }
    const int n = s->nv = s->pm.nv;
    if (n != m->nv) { delete s; return nullptr; }
    s->pd = new hy::Data(s->pm);
    s->shaped = cfg(hy::C_shaped)[0] != 0.0;
    s->redundant = cfg(hy::C_redundant)[0] != 0.0;
    s->kq = cfg(hy::C_kq)[0];
    s->dq = cfg(hy::C_dq)[0];
    std::memcpy(s->e6, cfg(hy::C_e6), sizeof(double) * 6);
    std::memcpy(s->e6m, cfg(hy::C_e6m), sizeof(double) * 6);
    std::memcpy(s->p_t, cfg(hy::C_p_t), sizeof(double) * 9);
    std::memcpy(s->gain, cfg(hy::C_gain), sizeof(double) * 72);
    std::memcpy(s->p_ref, cfg(hy::C_p_ref), sizeof(double) * 3);
    std::memcpy(s->r_ref, cfg(hy::C_r_ref), sizeof(double) * 9);
    std::memcpy(s->normal, cfg(hy::C_normal), sizeof(double) * 3);
    s->np_min = cfg(hy::C_np_min)[0];
    std::memcpy(s->plate_point, cfg(hy::C_plate_point), sizeof(double) * 3);
    s->tip_radius = cfg(hy::C_tip_radius)[0];
    s->q_post.assign(cfg(hy::C_q_post), cfg(hy::C_q_post) + n);
    s->lim.assign(cfg(hy::C_lim), cfg(hy::C_lim) + n);
    for (auto* vec : {&s->q, &s->v, &s->y, &s->zero, &s->jc, &s->mjc, &s->base, &s->tau_u,
                      &s->tau_s})
      vec->assign(n, 0.0);
    s->jac.assign(6 * n, 0.0);
    s->jm.assign(6 * n, 0.0);
    s->minv.assign(n * n, 0.0);
    s->J = hy::Matrix6x::Zero(6, n);
    s->friction = cfg(hy::C_friction)[0] != 0.0;
    s->dim = s->friction ? 3 : 1;
    s->jt.assign(2 * n, 0.0);
    s->drift_on = true;
    return s;
  } catch (...) {
    if (s) delete s->pd;
    delete s;
    return nullptr;
  }
}

HY_API void hy_destroy(void* h) {
  hy::Step* s = static_cast<hy::Step*>(h);
  if (s) delete s->pd;
  delete s;
}

// prepare() + compute() at MuJoCo's current state (after mj_step1), e.g. after a restore.
HY_API void hy_sync(void* h) {
  hy::Step* s = static_cast<hy::Step*>(h);
  s->prepare();
  s->compute();
}

// compute() if the current state has not been computed (the state after a divergence).
HY_API void hy_compute(void* h) {
  hy::Step* s = static_cast<hy::Step*>(h);
  if (!s->fresh) s->compute();
}

HY_API int hy_step(void* h, double u, int n) {
  return static_cast<hy::Step*>(h)->step(u, n, nullptr);
}

HY_API int hy_step_ref(void* h, double u, int n, const double* held) {
  return static_cast<hy::Step*>(h)->step(u, n, held);
}

HY_API void hy_set_ref(void* h, const double* held) { static_cast<hy::Step*>(h)->set_held(held); }

// The compiled floor of the benchmark: n x (mj_step2, mj_step1 and exactly the Pinocchio calls
// of prepare() + compute(), once each), without the OSC algebra. Leaves qfrc_applied as it is.
HY_TEST_API void hy_floor(void* h, int n) {
  hy::Step* s = static_cast<hy::Step*>(h);
  const int nv = s->nv;
  hy::Data& pd = *s->pd;
  for (int k = 0; k < n; ++k) {
    mj_step2(s->m, s->d);
    mj_step1(s->m, s->d);
    std::memcpy(s->q.data(), s->d->qpos, sizeof(double) * nv);
    std::memcpy(s->v.data(), s->d->qvel, sizeof(double) * nv);
    hy::VMap qm(s->q.data(), nv), vm(s->v.data(), nv), zm(s->zero.data(), nv);
    pinocchio::forwardKinematics(s->pm, pd, qm, vm, zm);
    pinocchio::computeJointJacobians(s->pm, pd);
    pinocchio::getFrameJacobian(s->pm, pd, s->fid, pinocchio::LOCAL_WORLD_ALIGNED, s->J);
    pinocchio::getFrameClassicalAcceleration(s->pm, pd, s->fid, pinocchio::LOCAL_WORLD_ALIGNED);
    pinocchio::updateFramePlacement(s->pm, pd, s->fid);
    pinocchio::computeMinverse(s->pm, pd, qm);
    pinocchio::rnea(s->pm, pd, qm, vm, zm);
  }
}

// The step's rotation log (log3_fast) of the row-major R, for the test against pin.log3.
HY_TEST_API void hy_log3(const double* rot, double* w) {
  const Eigen::Vector3d v = hy::log3_fast(Eigen::Map<const hy::Matrix3r>(rot));
  w[0] = v[0], w[1] = v[1], w[2] = v[2];
}

// Pinocchio terms at (q, v) for the self-check and the parity tests: M^-1 (nv x nv, row-major),
// h = C v + g (nv), the tip Jacobian (6 x nv, row-major, LOCAL_WORLD_ALIGNED) and its placement.
HY_API void hy_terms(void* h, const double* q, const double* v, double* minv, double* bias,
                     double* jac, double* pose) {
  hy::Step* s = static_cast<hy::Step*>(h);
  double jdv[6];
  s->kinematics(q, v, jac, jdv, pose, pose + 9, minv);
  Eigen::Map<const Eigen::VectorXd> qm(q, s->nv), vm(v, s->nv);
  const Eigen::VectorXd& nle = pinocchio::nonLinearEffects(s->pm, *s->pd, qm, vm);
  for (int i = 0; i < s->nv; ++i) bias[i] = nle[i];
}

}  // extern "C"

// The compiled closed loop (whole blocks of control periods): its own file, one unit.
#include "hyloop.cpp"
