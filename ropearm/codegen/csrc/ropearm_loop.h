/*
 * ropearm compiled time loop (ropearm_loop.c): the public API, its status codes and the
 * signal kinds of the input table. This header is the one definition of all three: the
 * Python side (ropearm/codegen/contract.py) reads it at import for its ctypes signatures,
 * status texts and signal-kind codes, and the FMU core (fmu_src/common/ra_fmu.c) includes it.
 *
 * Keep every prototype on the form `RA_LOOP_API <type> ropearm_<name>(<params>);` with
 * types from: void, int, long, double, const double*, double*, long* (contract.py maps
 * them to ctypes), and the comment after every enum entry a one-line human text.
 *
 * Visibility: built with -fvisibility=hidden everywhere. The model library (loaded by
 * ctypes) defines RA_LOOP_EXPORT, so these functions are exported from it; the FMU binaries
 * do not, so they export the FMI functions only.
 *
 * Units: SI. State, input and parameter layouts: ropearm/dynamics/layout.py.
 */
#ifndef ROPEARM_LOOP_H
#define ROPEARM_LOOP_H

#if defined(RA_LOOP_EXPORT) && defined(__GNUC__)
#define RA_LOOP_API __attribute__((visibility("default")))
#else
#define RA_LOOP_API
#endif

/* Status codes returned by every function below (0: success). */
typedef enum {
  RA_LOOP_OK = 0,        /* ok */
  RA_LOOP_NONFINITE = 1, /* the state became non-finite */
  RA_LOOP_ENERGY = 2,    /* the total energy grew by more than the energy limit factor */
  RA_LOOP_BADSIGNAL = 3, /* the input signal table or feedback block is malformed */
  RA_LOOP_NOMEM = 4,     /* out of memory */
  RA_LOOP_NEWTON = 5     /* the Newton iterations of the implicit method did not converge */
} RaLoopStatus;

/*
 * A signal table is a flat array: for every input channel, [kind, n, n parameters].
 * Rates are right derivatives: at a corner, the rate of the segment that starts there.
 * Channels: l_drive of every rope (their time derivative gives l_drive_rate), then the
 * RA_LOOP_N_WRENCH wrench components (platform force, platform torque, tip force, tip torque).
 */
typedef enum {
  RA_SIGNAL_CONSTANT = 0, /* [value] */
  RA_SIGNAL_RAMP = 1,     /* [t_start, t_end, value_start, value_end], held outside */
  RA_SIGNAL_SINE = 2,     /* [offset, amplitude, frequency_hz, phase_rad] */
  RA_SIGNAL_TABLE = 3,    /* [m, t_0..t_(m-1), v_0..v_(m-1)] piecewise linear, held outside */
  RA_SIGNAL_LINEAR = 4    /* [t_0, value, slope]: value + slope (t - t_0) (the FMU's inputs) */
} RaSignalKind;

/* wrench input channels after the ropes' (3 force and 3 torque each on platform and tip) */
#define RA_LOOP_N_WRENCH 12

/*
 * A feedback block (optional: fb_len 0 and fb, fb_state NULL for none, at no cost) is a
 * linear law on the drive channels, the signal table's drive signals being its feedforward
 * u_ff: [n_y, period_s, S (n_y x n_x), K (n_ropes x n_y), y_op (n_y), lo (n_ropes),
 * hi (n_ropes)], matrices row major, of length 2 + n_y n_x + n_ropes n_y + n_y + 2 n_ropes;
 * lo/hi may be -inf/+inf. drive = clamp(u_ff - K (S x - y_op), lo, hi) per rope.
 * period_s 0: continuous, at every stage (implicit: every Newton iterate's midpoint), its
 * rate u_ff_rate - K S xdot with xdot the last evaluated derivative (the previous stage's,
 * zeros before the first), 0 while clamped. period_s > 0: digital, the whole command (u_ff
 * included) computed from the step's start state when t >= k period_s and held (rate 0).
 * fb_state (1 + n_ropes + n_x: next sample index, held command, last derivative): zeros
 * before the first call of a run, then passed on unchanged between its calls.
 */
#define RA_LOOP_FB_HEADER 2

/* sizes of the compiled model: state, inputs, parameters, derived parameters, outputs */
RA_LOOP_API int ropearm_n_x(void);
RA_LOOP_API int ropearm_n_u(void);
RA_LOOP_API int ropearm_n_p(void);
RA_LOOP_API int ropearm_n_d(void);
RA_LOOP_API int ropearm_n_y(void);

/* derived parameters d (n_d) of the parameters p (n_p) */
RA_LOOP_API int ropearm_eval_derived(const double* p, double* d);

/* right-hand side xdot = f(x, u, p, d) */
RA_LOOP_API int ropearm_eval_ode(const double* x, const double* u, const double* p,
                                 const double* d, double* xdot);

/* outputs y(x, u, p, d) (layout: ropearm/dynamics/layout.py output_layout) */
RA_LOOP_API int ropearm_eval_outputs(const double* x, const double* u, const double* p,
                                     const double* d, double* y);

/* the right-hand side evaluated n times (benchmarks: no call overhead) */
RA_LOOP_API int ropearm_repeat_ode(const double* x, const double* u, const double* p,
                                   const double* d, double* xdot, long n);

/* inputs u at time t (s) from a signal table of sig_len values */
RA_LOOP_API int ropearm_eval_inputs(const double* sig, long sig_len, long n_ropes, double t,
                                    double* u);

/*
 * Explicit Runge-Kutta steps (tableau a: stages x stages row major, b, c) of dt (s) from
 * state x at t0 (s): n_out samples, each after `decim` steps (time, state, outputs and, if
 * out_drive is not NULL, the n_ropes drive commands in effect). x holds the last state on
 * return; *n_done is the number of samples written and *t_stop the time reached (s).
 * RA_LOOP_NONFINITE / RA_LOOP_ENERGY stop early (energy_limit in J). Feedback: see above.
 */
RA_LOOP_API int ropearm_integrate(const double* p, const double* d, double* x, double t0,
                                  double dt, long n_out, long decim, const double* sig,
                                  long sig_len, long n_ropes, const double* fb, long fb_len,
                                  double* fb_state, int stages, const double* a,
                                  const double* b, const double* c, double energy_limit,
                                  double* out_t, double* out_x, double* out_y,
                                  double* out_drive, long* n_done, double* t_stop);

/* only in libraries of models with the generated Jacobian (ode_jvp) */
#ifdef RA_WITH_JVP
/* out = J dx, J = d(xdot)/dx */
RA_LOOP_API int ropearm_eval_jvp(const double* x, const double* u, const double* p,
                                 const double* d, const double* dx, double* out);

/*
 * Implicit midpoint steps, same contract as ropearm_integrate; Newton tolerance on every
 * update |dx_i| <= atol + rtol |x_i|; stats[0] += Newton iterations, stats[1] += Jacobian
 * refreshes.
 */
RA_LOOP_API int ropearm_integrate_implicit(const double* p, const double* d, double* x,
                                           double t0, double dt, long n_out, long decim,
                                           const double* sig, long sig_len, long n_ropes,
                                           const double* fb, long fb_len, double* fb_state,
                                           double rtol, double atol, int max_iter,
                                           double energy_limit, double* out_t, double* out_x,
                                           double* out_y, double* out_drive, long* n_done,
                                           double* t_stop, long* stats);
#endif

#endif
