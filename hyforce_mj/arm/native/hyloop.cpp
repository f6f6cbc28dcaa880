// Compiled closed loop: whole blocks of control periods of hyforce_mj/loop/sampled.py's
// run_sampled for an affine controller and the built-in sensor pipeline (see hyloop.h), the
// same operations in the same order as the Python loop (sampled.run_sampled, sensing.Sensor
// and ForcePipeline, affine.AffineController / AffineGuard, ArmPlant.state / step) so that
// every number is the same. Included at the end of hystep.cpp (one translation unit: the
// Pinocchio headers are compiled once); uses hy::Step from there.

#include <cmath>
#include <vector>

#include "hyloop.h"

namespace hy {

enum LoopConfigField {
#define HY_X(name, size) L_##name,
  HY_LOOP_CONFIG_FIELDS(HY_X)
#undef HY_X
  L_COUNT
};
enum LoopInfoField {
#define HY_X(name, size) I_##name,
  HY_LOOP_INFO_FIELDS(HY_X)
#undef HY_X
  I_COUNT
};

#define HY_STR(name, size) #name "=" #size ";"
static const char kLoopLayout[] =
    "config:" HY_LOOP_CONFIG_FIELDS(HY_STR) "|info:" HY_LOOP_INFO_FIELDS(HY_STR);
#undef HY_STR

struct Guard {
  double w1, w2, w3, w0;
  int target;
  bool strict;
  // AffineGuard.value: the zero coefficients' terms left out, left to right
  double value(double x1, double x2, double fc) const {
    double v = 0.0;
    bool first = true;
    const double w[3] = {w1, w2, w3}, x[3] = {x1, x2, fc};
    for (int i = 0; i < 3; ++i) {
      if (w[i] != 0.0) {
        v = first ? w[i] * x[i] : v + w[i] * x[i];
        first = false;
      }
    }
    return first ? w0 : v + w0;
  }
  bool active(double x1, double x2, double fc) const {
    const double v = value(x1, x2, fc);
    return strict ? v > 0.0 : v >= 0.0;
  }
  // AffineGuard.measured (Jump.value)
  double measured(double x1, double x2, double fc) const {
    if (w1 == 0.0 && w2 == 0.0) return fc;
    if (w2 == 0.0 && w3 == 0.0) return x1;
    return w1 * x1 + w2 * x2 + w3 * fc;
  }
};

struct Loop {
  Step* s;
  double c[L_COUNT];
  double* info;
  std::vector<double> law;      // 4 per mode
  std::vector<int> first;       // n_modes + 1
  std::vector<Guard> guards;
  // run state
  long k = 0;
  int q = 0;
  long j = 0;
  double u_held = 0.0, last_jump = 0.0;
  bool any_jump = false, stepped = false;
  // the [sensor] pipeline's state (sensing.ForcePipeline)
  long pk = 0;
  double d = 0.0, z = 0.0, held = 0.0;
  bool z_set = false;
  std::vector<double> win;      // moving-average window (oldest first from win_head)
  int win_n = 0, win_head = 0;
  std::vector<double> line;     // delay line (ring of delay + 1)
  int line_head = 0;
  bool line_set = false;

  double output(int mode, double x1, double x2, double fc) const {
    const double* a = &law[4 * mode];
    return a[0] * x1 + a[1] * x2 + a[2] * fc + a[3];  // Affine.__call__'s order
  }
  int jump(int mode, double x1, double x2, double fc, int* gi) const {
    for (int g = first[mode]; g < first[mode + 1]; ++g)
      if (guards[g].active(x1, x2, fc)) {
        *gi = g - first[mode];
        return guards[g].target;
      }
    *gi = -1;
    return mode;
  }
  // ForcePipeline.shape (stages 3-6) on one sample
  double shape(double y) {
    const long kk = pk++;
    double zz;
    if (c[L_lowpass] != 0.0) {
      zz = z_set ? z + c[L_alpha] * (y - z) : y;
    } else if (c[L_average] > 1.0) {
      const int cap = static_cast<int>(win.size());
      if (win_n < cap) {
        win[(win_head + win_n) % cap] = y;
        ++win_n;
      } else {
        win[win_head] = y;
        win_head = (win_head + 1) % cap;
      }
      double sum = 0.0;  // Python's sum(): 0 + w0 + w1 + ...
      for (int i = 0; i < win_n; ++i) sum += win[(win_head + i) % cap];
      zz = sum / win_n;
    } else {
      zz = y;
    }
    z = zz;
    z_set = true;
    if (kk % static_cast<long>(c[L_hold]) == 0) held = zz;
    double h = held;
    const double qs = c[L_quantization];
    if (qs > 0.0) h = qs * std::nearbyint(h / qs);  // numpy's round: half to even
    const int delay = static_cast<int>(c[L_delay]);
    if (delay == 0) return h;
    if (!line_set) {
      line.assign(delay + 1, h);
      line_set = true;
      line_head = 0;
      return line[0];
    }
    line[line_head] = h;
    line_head = (line_head + 1) % (delay + 1);
    return line[line_head];
  }
  // ArmPlant.state's force: NativeStep.normal_state under the held command
  double force(double u) const {
    double* const* F = s->F;
    if (F[O_contact][0] == 0.0) return 0.0;
    if (s->friction) {
      double f1, f2;
      const double aref = F[O_aref][0], g0 = F[O_g0][0], gu = F[O_gu][0];
      const double* at = F[O_aref_t];
      const double* g0t = F[O_g0_t];
      const double* gut = F[O_gu_t];
      return cone_force(g0 + gu * u - aref, g0t[0] + gut[0] * u - at[0],
                        g0t[1] + gut[1] * u - at[1], gu, gut[0], gut[1], F[O_r_n][0],
                        F[O_r_t][0], F[O_mu_r][0], F[O_mu_f][0], &f1, &f2);
    }
    const double fr = (F[O_aref][0] - F[O_g0][0] - F[O_gu][0] * u) / F[O_denom][0];
    return fr > 0.0 ? fr : 0.0;  // Python's max(0.0, fr)
  }

  int block(int count, const double* noise, const double* drift, double* rows,
            double* samples, double* jumps) {
    long nr = 0, ns = 0, nj = 0, nd = 0;
    int status = HY_LOOP_BLOCK;
    const double mm = c[L_mm];
    const long n = static_cast<long>(c[L_n]);
    const int zeno = static_cast<int>(c[L_zeno_jumps]);
    const long max_jumps = static_cast<long>(c[L_max_jumps]);
    const double dwell = c[L_chatter_dwell];
    std::vector<int> chain(zeno + 1), fired(zeno + 1);
    auto row = [&](double t, double x1, double x2, double fc, double fm, int mode, double u) {
      double* r = rows + 8 * nr++;
      r[0] = t, r[1] = static_cast<double>(j), r[2] = x1, r[3] = x2, r[4] = fc, r[5] = fm;
      r[6] = mode, r[7] = u;
    };
    for (int i = 0; i < count; ++i) {
      const double t = s->d->time;
      const double x1 = s->F[O_x1][0] / mm, x2 = s->F[O_x2][0] / mm;
      const double fc = force(u_held);
      info[I_t] = t;
      info[I_x1] = x1;
      if (!(std::isfinite(x1) && std::isfinite(x2) && std::isfinite(fc))) {
        status = HY_LOOP_NOT_FINITE;
        break;
      }
      if (x1 > c[L_penetration_limit]) {
        status = HY_LOOP_PENETRATION;
        break;
      }
      double* sm = samples + 3 * ns++;
      sm[0] = t, sm[1] = x1, sm[2] = x2;
      // Sensor.measure
      double f = fc;
      if (c[L_pipe] != 0.0) {
        if (c[L_drift] != 0.0 && pk > 0) d += c[L_drift_step] * drift[nd++];
        f = f + c[L_bias] + d;
      }
      double y1 = x1, y2 = x2;
      if (c[L_noisy] != 0.0) {
        const double* nz = noise + 3 * i;
        y1 = x1 + nz[0], y2 = x2 + nz[1], f = f + nz[2];
      }
      if (c[L_pipe] != 0.0) f = shape(f);
      // the chain of jumps at this instant (sampled._chain), then each one (run_sampled)
      int len = 0, mode = q, gi;
      for (int m = 0; m <= zeno; ++m) {
        const int nq = jump(mode, y1, y2, f, &gi);
        if (nq == mode) break;
        fired[len] = gi;
        chain[len++] = nq;
        mode = nq;
      }
      for (int m = 0; m < len && status == HY_LOOP_BLOCK; ++m) {
        if (j >= max_jumps) { status = HY_LOOP_JUMPS; break; }
        if (dwell > 0.0 && any_jump && 0.0 < t - last_jump && t - last_jump < dwell) {
          info[I_gap] = t - last_jump;
          status = HY_LOOP_CHATTER;
          break;
        }
        if (len > zeno) { status = HY_LOOP_ZENO; break; }
        const Guard& g = guards[first[q] + fired[m]];
        double* jp = jumps + 6 * nj++;
        jp[0] = t, jp[1] = static_cast<double>(j), jp[2] = q, jp[3] = chain[m];
        jp[4] = fired[m], jp[5] = g.measured(y1, y2, f);
        row(t, x1, x2, fc, f, q, output(q, y1, y2, f));
        ++j;
        q = chain[m];
        last_jump = t;
        any_jump = true;
      }
      if (status != HY_LOOP_BLOCK) break;
      const double u = output(q, y1, y2, f);
      info[I_u] = u;
      row(t, x1, x2, fc, f, q, u);
      if (k == n) { status = HY_LOOP_TIME; break; }
      if (c[L_stop] != 0.0 && q == static_cast<int>(c[L_stop_mode])) {
        const double z1 = x1 - c[L_stop_x1f];  // QuadraticStop.__call__'s arithmetic
        const double v = c[L_stop_a] * z1 * z1 + 2.0 * c[L_stop_c] * z1 * x2 +
                         c[L_stop_b] * x2 * x2;
        if (v < c[L_stop_level]) { status = HY_LOOP_STOPPED; break; }
      }
      if (!std::isfinite(u)) { status = HY_LOOP_BAD_U; break; }
      u_held = u;
      stepped = true;
      const int diverged = s->step(u, static_cast<int>(c[L_steps]), nullptr);
      ++k;
      if (diverged) { status = HY_LOOP_ARM; break; }
    }
    info[I_k] = static_cast<double>(k);
    info[I_q] = q;
    info[I_j] = static_cast<double>(j);
    info[I_rows] = static_cast<double>(nr);
    info[I_samples] = static_cast<double>(ns);
    info[I_jumps] = static_cast<double>(nj);
    info[I_u_held] = u_held;
    info[I_stepped] = stepped ? 1.0 : 0.0;
    return status;
  }
};

}  // namespace hy

extern "C" {

HY_API int hy_loop_version(void) { return HY_LOOP_VERSION; }

HY_API const char* hy_loop_layout(void) { return hy::kLoopLayout; }

HY_API void* hy_loop_create(void* step, const double* config, const double* table, double q0,
                            double u_held, double* info) {
  hy::Loop* L = nullptr;
  try {
    L = new hy::Loop();
    L->s = static_cast<hy::Step*>(step);
    for (int i = 0; i < hy::L_COUNT; ++i) L->c[i] = config[i];
    L->info = info;
    const int nm = static_cast<int>(L->c[hy::L_n_modes]);
    const int ng = static_cast<int>(L->c[hy::L_n_guards]);
    L->law.assign(table, table + 4 * nm);
    const double* fi = table + 4 * nm;
    for (int i = 0; i <= nm; ++i) L->first.push_back(static_cast<int>(fi[i]));
    const double* gs = fi + nm + 1;
    for (int g = 0; g < ng; ++g) {
      const double* w = gs + 6 * g;
      L->guards.push_back({w[0], w[1], w[2], w[3], static_cast<int>(w[4]), w[5] != 0.0});
    }
    L->q = static_cast<int>(q0);
    L->u_held = u_held;
    const int avg = static_cast<int>(L->c[hy::L_average]);
    L->win.assign(avg > 1 ? avg : 1, 0.0);
    return L;
  } catch (...) {
    delete L;
    return nullptr;
  }
}

HY_API void hy_loop_destroy(void* h) { delete static_cast<hy::Loop*>(h); }

HY_API int hy_loop_block(void* h, int count, const double* noise, const double* drift,
                         double* rows, double* samples, double* jumps) {
  return static_cast<hy::Loop*>(h)->block(count, noise, drift, rows, samples, jumps);
}

}  // extern "C"
