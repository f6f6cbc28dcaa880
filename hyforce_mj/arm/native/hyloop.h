// hyloop.h: the C interface of the compiled closed loop (hyloop.cpp, compiled inside
// hystep.cpp's translation unit), declared once.
//
// Whole blocks of control periods of hyforce_mj/loop/sampled.py's run_sampled for an affine
// controller (core/affine.py AffineController) and the built-in sensor pipeline
// (sim/sensing.py Sensor: noise + [sensor] stages on the contact force): at each sample the
// state, the divergence checks, the measurement, the chain of jumps, u, the trace rows, then
// the compiled step (hystep.cpp) for one period. The Python side (arm/native/block.py) reads
// HY_LOOP_VERSION and the field lists below from this file and checks them against
// hy_loop_layout(); arm/native/block.PROTOTYPES mirrors the functions. Change a list or a
// signature -> bump HY_LOOP_VERSION.
//
// Vectors of doubles, fields in list order, sizes integers. Units: mm, mm/s, N, s (the run
// loop's), the step's own state in SI.

#ifndef HYFORCE_HYLOOP_H_
#define HYFORCE_HYLOOP_H_

#define HY_LOOP_VERSION 2

// Config: fixed for one run. The controller table follows in its own vector: per mode
// (kx1, kx2, kfc, u0), then per mode the index of its first guard (n_modes + 1 entries),
// then per guard (w1, w2, w3, w0, target, strict), modes' guards in file order.
#define HY_LOOP_CONFIG_FIELDS(X)                                                              \
  X(mm, 1)               /* metres per millimetre (units.MM)                               */ \
  X(steps, 1)            /* physics steps per control period                               */ \
  X(n, 1)                /* the run's last sample index (duration / period)                */ \
  X(max_jumps, 1)                                                                             \
  X(penetration_limit, 1) /* [mm]                                                          */ \
  X(chatter_dwell, 1)    /* [s]; 0: off                                                    */ \
  X(zeno_jumps, 1)       /* jumps at one instant before "zeno"                             */ \
  X(noisy, 1)            /* 1: (x1, x2, fc) noise handed over per sample                   */ \
  X(pipe, 1)             /* 1: the [sensor] stages are on                                  */ \
  X(bias, 1)             /* [N]                                                            */ \
  X(drift, 1)            /* 1: the drift's random walk is on                               */ \
  X(drift_step, 1)       /* drift * sqrt(dt) [N]                                           */ \
  X(lowpass, 1)          /* 1: first-order low-pass                                        */ \
  X(alpha, 1)            /* its 1 - exp(-2 pi fc dt)                                       */ \
  X(average, 1)          /* moving-average samples (used when > 1 and no low-pass)         */ \
  X(hold, 1)             /* sample-hold samples (>= 1)                                     */ \
  X(quantization, 1)     /* [N]; 0: off                                                    */ \
  X(delay, 1)            /* samples                                                        */ \
  X(n_modes, 1)                                                                               \
  X(n_guards, 1)                                                                              \
  X(stop, 1)             /* 1: stop when q = stop_mode and V < stop_level (true state):    */ \
  X(stop_mode, 1)        /* V = a z1 z1 + 2 c z1 x2 + b x2 x2, z1 = x1 - stop_x1f          */ \
  X(stop_x1f, 1)         /* (core/certificate.QuadraticStop) [mm]                          */ \
  X(stop_a, 1)                                                                                \
  X(stop_c, 1)                                                                                \
  X(stop_b, 1)                                                                                \
  X(stop_level, 1)

// Info: written by every hy_loop_block call (the run's position and the block's counts).
#define HY_LOOP_INFO_FIELDS(X)                                                                \
  X(k, 1)                /* the next sample index                                          */ \
  X(q, 1)                /* the mode                                                       */ \
  X(j, 1)                /* jumps so far                                                   */ \
  X(rows, 1)             /* trace rows written by this block                               */ \
  X(samples, 1)          /* checked samples written by this block (t, x1, x2)              */ \
  X(jumps, 1)            /* jumps written by this block                                    */ \
  X(t, 1)                /* the last sample's t [s] (the messages')                        */ \
  X(x1, 1)               /* its x1 [mm]                                                    */ \
  X(gap, 1)              /* zeno by chatter: the time since the last jump [s]              */ \
  X(u, 1)                /* the last command computed [N]                                  */ \
  X(u_held, 1)           /* the command held by the plant (the last one stepped) [N]       */ \
  X(stepped, 1)          /* 1: a period was stepped                                        */

// hy_loop_block's return: why the block ended.
#define HY_LOOP_BLOCK 0      // its samples done, the run goes on
#define HY_LOOP_TIME 1       // the last sample (k == n) done: "time"
#define HY_LOOP_NOT_FINITE 2 // the state is not finite at sample k: "diverged"
#define HY_LOOP_PENETRATION 3  // x1 > penetration_limit at sample k: "diverged"
#define HY_LOOP_JUMPS 4      // max_jumps reached: "jumps"
#define HY_LOOP_CHATTER 5    // two jumps closer than chatter_dwell: "zeno"
#define HY_LOOP_ZENO 6       // more than zeno_jumps jumps at one instant: "zeno"
#define HY_LOOP_BAD_U 7      // a non-finite command before a step: "diverged"
#define HY_LOOP_ARM 8        // the step diverged (hy_step returned 1): "diverged"
#define HY_LOOP_STOPPED 9    // the stop condition held at sample k (after its rows): "stopped"

#ifndef HY_API
#define HY_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

HY_API int hy_loop_version(void);
// "config:name=size;...|info:name=size;..." as written above
HY_API const char* hy_loop_layout(void);
// A run of the closed loop on the step `step` (hy_create's), from mode q0 with u_held the
// plant's held command; `config` and `table` are copied, `info` kept (written by every call).
HY_API void* hy_loop_create(void* step, const double* config, const double* table, double q0,
                            double u_held, double* info);
HY_API void hy_loop_destroy(void* h);
// Up to `count` samples from info.k: `noise` (count x 3, the x1, x2, fc noise of each sample,
// if noisy), `drift` (the drift's standard normals, one per sample after the run's first, if
// on); writes `rows` (x 8: t, j, x1, x2, fc, fm, q, u; at most count * (zeno_jumps + 1)),
// `samples` (x 3: t, x1, x2 of each sample past its checks) and `jumps` (x 6: t, j, q_from,
// q_to, guard index within q_from's, value). Returns HY_LOOP_*.
HY_API int hy_loop_block(void* h, int count, const double* noise, const double* drift,
                         double* rows, double* samples, double* jumps);

#ifdef __cplusplus
}
#endif

#endif  // HYFORCE_HYLOOP_H_
