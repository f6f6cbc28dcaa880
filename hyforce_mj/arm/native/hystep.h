// hystep.h: the C interface of the compiled arm step (hystep.cpp), declared once.
//
// The Python side (hyforce_mj/arm/native/abi.py) reads HY_ABI_VERSION and the two field
// lists below from this file, builds its config vector and output views from them, and
// checks them against the library's own hy_abi_version() and hy_layout() before any call.
// Change a list here -> bump HY_ABI_VERSION; nothing else has to be edited. The functions
// (HY_API: the step's; HY_TEST_API: test and benchmark hooks, never looked up by the step)
// are mirrored by abi.PROTOTYPES and abi.TESTING, which tests/test_arm_native.py checks
// against this file: change a signature -> edit that table too and bump HY_ABI_VERSION.
//
// Both vectors are arrays of doubles, fields in list order, each of the given size; sizes are
// an integer, NJ (the arm's joints, = NV, its dofs) or NV, or an integer times one of them.
// Integers (indices, flags) travel as doubles (exact below 2^53). SI units throughout.
// The contact-force fields (contact .. mu_f) are adjacent: Python reads them in one go.

#ifndef HYFORCE_HYSTEP_H_
#define HYFORCE_HYSTEP_H_

#define HY_ABI_VERSION 4

// Config: everything hy_create needs besides MuJoCo's model and data.
#define HY_CONFIG_FIELDS(X)                                                                   \
  X(parent, NJ)          /* Pinocchio parent of joint i (1-based joints, 0 = universe)    */ \
  X(axis, NJ)            /* 0, 1, 2: revolute about x, y, z                                */ \
  X(placement, 12 * NJ)  /* joint placements: rotation (row-major 3x3), translation        */ \
  X(inertia, 13 * NJ)    /* mass, lever (3), rotational inertia about the lever (3x3)      */ \
  X(frame_parent, 1)     /* joint carrying the tip frame                                   */ \
  X(frame_placement, 12) /* tip frame in that joint: rotation (row-major), translation     */ \
  X(gravity, 3)          /* [m/s^2]                                                        */ \
  X(shaped, 1)           /* 1: m x1'' = u - f with the plant mass; 0: natural inertia      */ \
  X(redundant, 1)        /* 1: null-space posture task (nv > 6)                            */ \
  X(kq, 1)               /* posture stiffness [1/s^2]                                      */ \
  X(dq, 1)               /* posture damping [1/s]                                          */ \
  X(e6, 6)               /* normal task direction (e3, 0)                                  */ \
  X(e6m, 6)              /* e6 / plant mass [1/kg]                                         */ \
  X(p_t, 9)              /* tangential projector I - e3 e3^T (row-major)                   */ \
  X(gain, 72)            /* held-direction PD gains G (6 x 12, row-major)                  */ \
  X(p_ref, 3)            /* held tip position [m]                                          */ \
  X(r_ref, 9)            /* held tip rotation (row-major)                                  */ \
  X(q_post, NV)          /* posture reference [rad]                                        */ \
  X(lim, NV)             /* torque limits [N*m]                                            */ \
  X(normal, 3)           /* plate outward normal                                           */ \
  X(np_min, 1)           /* divergence bound on n.p [m]                                    */ \
  X(plate_point, 3)      /* [m]                                                            */ \
  X(tip_radius, 1)       /* [m]                                                            */ \
  X(friction, 1)         /* 1: the contact has friction rows n, t1, t2 (condim 3, elliptic) */

// Output: written by the library, read by Python through views (no call needed).
#define HY_OUT_FIELDS(X)                                                                      \
  X(p, 3)                /* tip position [m]                                               */ \
  X(twist, 6)            /* J v [m/s, rad/s]                                               */ \
  X(contact, 1)          /* 1 if the tip/plate contact row exists                          */ \
  X(aref, 1)             /* a_ref of the contact row; f = max(0, (aref - g0 - gu u)/denom) */ \
  X(g0, 1)                                                                                    \
  X(gu, 1)                                                                                    \
  X(denom, 1)                                                                                 \
  X(x1, 1)               /* penetration r - n.(p - p_s) [m]                                */ \
  X(x2, 1)               /* its rate e3.p' [m/s]                                           */ \
  X(r_n, 1)              /* friction: R of the normal row [1/kg]                           */ \
  X(aref_t, 2)           /* friction rows: a_ref, g0, gu as for the normal row             */ \
  X(g0_t, 2)                                                                                  \
  X(gu_t, 2)                                                                                  \
  X(r_t, 1)              /* R of the friction rows [1/kg]                                  */ \
  X(mu_r, 1)             /* MuJoCo's regularised cone mjContact.mu                         */ \
  X(mu_f, 1)             /* friction coefficient mjContact.friction[0]                     */ \
  X(drift_t, 1)          /* largest |p_t (p - p_ref)| [m]                                  */ \
  X(drift_r, 1)          /* largest |log3(R R_ref^T)| [rad]                                */ \
  X(f_err, 1)            /* largest |f_applied - f_predicted| [N]                          */ \
  X(f_applied, 1)        /* normal force MuJoCo applied in the last physics step [N]       */ \
  X(ft_applied, 2)       /* friction rows MuJoCo applied in the last physics step [N]      */ \
  X(ft_err, 1)           /* largest |f_t applied - predicted| [N]                          */ \
  X(saturated, 1)        /* physics steps with a torque clipped at its limit               */ \
  X(other, 1)            /* physics steps with constraint rows besides the contact         */ \
  X(steps, 1)            /* physics steps taken                                            */ \
  X(peak, NV)            /* running max of |tau| / tau_limit                               */

#ifndef HY_API
#define HY_API __attribute__((visibility("default")))
#endif
#ifndef HY_TEST_API
#define HY_TEST_API HY_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

struct mjModel_;
struct mjData_;

HY_API int hy_abi_version(void);
// "config:name=size;...|out:name=size;..." with the sizes as written above
HY_API const char* hy_layout(void);
// mjcb_passive-compatible. On the thread between hy_capture_begin() and hy_capture_end() it
// records (m, d) for the next hy_create on that thread: MuJoCo calls it with its raw model and
// data when installed with mujoco.set_mjcb_passive() around one mujoco.mj_passive(m, d) (the
// documented way to reach C from the bindings: callbacks). On any other thread (another model
// stepping while it is installed) it waits for hy_capture_end(), then calls the mjcb_passive
// installed again by then (the other user's own callback), so that step still gets it.
HY_API void hy_capture(const struct mjModel_* m, struct mjData_* d);
HY_API void hy_capture_begin(void);  // open the capture window on this thread
HY_API void hy_capture_end(void);    // close it (after mjcb_passive is restored); wakes waiters
// A step bound to the captured (m, d); NULL if nothing was captured, sizes disagree or the
// model is not supported. `config` is read, `out` kept (written by every later call).
HY_API void* hy_create(int nj, int nv, const double* config, double* out);
HY_API void hy_destroy(void* h);
HY_API void hy_sync(void* h);     // prepare + compute at MuJoCo's current state (after mj_step1)
HY_API void hy_compute(void* h);  // compute, if the current state has not been
HY_API int hy_step(void* h, double u, int n);  // n physics steps under u; 0 ok, 1 diverged
// hy_step with a moving held reference: held[6k .. 6k+5] = p_ref [m] and a_ref + dh v_ref
// [m/s^2] of the state after physics step k (n x 6, row-major)
HY_API int hy_step_ref(void* h, double u, int n, const double* held);
HY_API void hy_set_ref(void* h, const double* held);  // the current state's held reference (6)
// Pinocchio terms at (q, v), for the start-state self-check (and the parity tests): M^-1
// (nv x nv, row-major), h = C v + g (nv), the tip Jacobian (6 x nv, row-major,
// LOCAL_WORLD_ALIGNED) and its placement (R row-major, p)
HY_API void hy_terms(void* h, const double* q, const double* v, double* minv, double* bias,
                     double* jac, double* pose);

// Test and benchmark hooks (hyforce_mj/arm/native/_testing.py; not used by the step).
HY_TEST_API void hy_floor(void* h, int n);  // the benchmark's compiled floor
HY_TEST_API int hy_capture_waiting(void);   // threads waiting in hy_capture for the window
HY_TEST_API void hy_log3(const double* rot, double* w);  // the step's log3 (R row-major, 3)

#ifdef __cplusplus
}
#endif

#endif  // HYFORCE_HYSTEP_H_
