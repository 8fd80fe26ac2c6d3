/*
 * ropearm compiled time loop: fixed-step explicit Runge-Kutta integration of the
 * CasADi-generated right-hand side, input signals evaluated in C, decimated output.
 * The public API, status codes and signal kinds are declared in ropearm_loop.h.
 *
 * Everything here is reentrant: no global mutable state; every call allocates its own work
 * arrays, so one library serves many threads and simulations at once.
 *
 * Units: SI. State, input and parameter layouts: ropearm/dynamics/layout.py.
 */
#include "ropearm_loop.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ropearm_derived.h"
#include "ropearm_ode.h"
#include "ropearm_outputs.h"
#ifdef RA_WITH_JVP
#include "ropearm_ode_jvp.h"
#endif

#define RA_TWO_PI 6.283185307179586476925286766559

/* ---------------------------------------------------------------- input signals */
/* The signal table and its kinds (RaSignalKind): see ropearm_loop.h. */
static double sig_eval(const double* s, double t, double* rate) {
  int kind = (int)s[0];
  const double* a = s + 2;
  *rate = 0.0;
  switch (kind) {
    case RA_SIGNAL_CONSTANT:
      return a[0];
    case RA_SIGNAL_RAMP: {
      double t0 = a[0], t1 = a[1], v0 = a[2], v1 = a[3];
      if (t < t0) return v0;
      if (t >= t1) return v1;
      *rate = (v1 - v0) / (t1 - t0);
      return v0 + (t - t0) * *rate;
    }
    case RA_SIGNAL_SINE: {
      double w = RA_TWO_PI * a[2];
      *rate = a[1] * w * cos(w * t + a[3]);
      return a[0] + a[1] * sin(w * t + a[3]);
    }
    case RA_SIGNAL_TABLE: {
      long m = (long)a[0];
      const double* ts = a + 1;
      const double* vs = a + 1 + m;
      if (t < ts[0]) return vs[0];
      if (t >= ts[m - 1]) return vs[m - 1];
      long lo = 0, hi = m - 1;
      while (hi - lo > 1) {
        long mid = (lo + hi) / 2;
        if (ts[mid] <= t) lo = mid; else hi = mid;
      }
      *rate = (vs[hi] - vs[lo]) / (ts[hi] - ts[lo]);
      return vs[lo] + (t - ts[lo]) * *rate;
    }
    case RA_SIGNAL_LINEAR:
      *rate = a[2];
      return a[1] + a[2] * (t - a[0]);
    default:
      return NAN;
  }
}

/* Offsets of every channel in the signal table; -1 on a malformed table. */
static int sig_index(const double* sig, long len, long n_channels, long* offsets) {
  long k = 0;
  for (long c = 0; c < n_channels; ++c) {
    if (k + 2 > len) return -1;
    offsets[c] = k;
    k += 2 + (long)sig[k + 1];
  }
  return k == len ? 0 : -1;
}

static void inputs_at(const double* sig, const long* offsets, long n_ropes, double t, double* u) {
  double rate;
  for (long r = 0; r < n_ropes; ++r) {
    u[r] = sig_eval(sig + offsets[r], t, &rate);
    u[n_ropes + r] = rate;
  }
  for (long c = 0; c < RA_LOOP_N_WRENCH; ++c)
    u[2 * n_ropes + c] = sig_eval(sig + offsets[n_ropes + c], t, &rate);
}

/* ---------------------------------------------------------------- feedback law */
/*
 * The feedback block (layout: ropearm_loop.h) read in place, and its state
 * [k_next, held command (n_ropes), last state derivative (n_x)] kept by the caller between
 * calls. Without a block (fb_len == 0) nothing here runs: one test per stage.
 */
typedef struct {
  int on;         /* a block was given */
  long ny;        /* sensor values */
  double period;  /* s; 0: continuous */
  const double *S, *K, *yop, *lo, *hi;
  double* k_next; /* next sample index (digital) */
  double* held;   /* held drive command (digital) */
  double* xdot;   /* the last evaluated state derivative (continuous: the rate term) */
  double* y;      /* work: S x, then S xdot (n_y each) */
} ra_fb;

/* 0 on success, RA_LOOP_BADSIGNAL for a malformed block, RA_LOOP_NOMEM. */
static int fb_setup(const double* fb, long fb_len, double* fb_state, long n_ropes, int nx,
                    ra_fb* F) {
  memset(F, 0, sizeof *F);
  if (fb_len == 0) return RA_LOOP_OK;
  if (!fb || !fb_state || fb_len < RA_LOOP_FB_HEADER) return RA_LOOP_BADSIGNAL;
  long ny = (long)fb[0];
  if (!(fb[0] >= 0.0) || (double)ny != fb[0] || !(fb[1] >= 0.0) || !isfinite(fb[1]))
    return RA_LOOP_BADSIGNAL;
  if (fb_len != RA_LOOP_FB_HEADER + ny * nx + n_ropes * ny + ny + 2 * n_ropes)
    return RA_LOOP_BADSIGNAL;
  F->y = (double*)malloc(sizeof(double) * (size_t)(2 * ny + 1));
  if (!F->y) return RA_LOOP_NOMEM;
  F->on = 1;
  F->ny = ny;
  F->period = fb[1];
  F->S = fb + RA_LOOP_FB_HEADER;
  F->K = F->S + ny * nx;
  F->yop = F->K + n_ropes * ny;
  F->lo = F->yop + ny;
  F->hi = F->lo + n_ropes;
  F->k_next = fb_state;
  F->held = fb_state + 1;
  F->xdot = fb_state + 1 + n_ropes;
  return RA_LOOP_OK;
}

static void fb_free(ra_fb* F) { free(F->y); }

/*
 * The law on the drive channels of u (u holds the feedforward: drive and its rate):
 * drive = clamp(u_ff - K (S x - y_op), lo, hi); rate = u_ff_rate - K S xdot with xdot the
 * last evaluated derivative (zeros at a digital sample), 0 where clamped.
 */
static void fb_law(const ra_fb* F, long n_ropes, int nx, const double* x, double* u) {
  const long ny = F->ny;
  double* y = F->y;
  double* yd = F->y + ny;
  for (long i = 0; i < ny; ++i) {
    const double* s = F->S + i * nx;
    double acc = 0.0, accd = 0.0;
    for (int j = 0; j < nx; ++j) {
      acc += s[j] * x[j];
      accd += s[j] * F->xdot[j];
    }
    y[i] = acc - F->yop[i];
    yd[i] = accd;
  }
  for (long r = 0; r < n_ropes; ++r) {
    const double* k = F->K + r * ny;
    double c = u[r], rate = u[n_ropes + r];
    for (long i = 0; i < ny; ++i) {
      c -= k[i] * y[i];
      rate -= k[i] * yd[i];
    }
    if (c < F->lo[r]) { c = F->lo[r]; rate = 0.0; }
    if (c > F->hi[r]) { c = F->hi[r]; rate = 0.0; }
    u[r] = c;
    u[n_ropes + r] = rate;
  }
}

/* Digital law: sample at t if t has reached k_next * period (u: the feedforward at t). */
static void fb_sample(const ra_fb* F, long n_ropes, int nx, double t, const double* x,
                      double* u) {
  if (t < (*F->k_next - 1e-6) * F->period) return;
  memset(F->xdot, 0, sizeof(double) * (size_t)nx); /* no rate term in the held command */
  fb_law(F, n_ropes, nx, x, u);
  memcpy(F->held, u, sizeof(double) * (size_t)n_ropes);
  *F->k_next = floor(t / F->period + 1e-6) + 1.0;
}

/*
 * The drive channels of u (holding the feedforward at the stage time) at stage state x:
 * the continuous law, or the held command with rate 0.
 */
static void fb_apply(const ra_fb* F, long n_ropes, int nx, const double* x, double* u) {
  if (F->period > 0.0) {
    memcpy(u, F->held, sizeof(double) * (size_t)n_ropes);
    memset(u + n_ropes, 0, sizeof(double) * (size_t)n_ropes);
  } else {
    fb_law(F, n_ropes, nx, x, u);
  }
}

/* after a right-hand side evaluation: keep xdot for the next stage's rate term */
static void fb_keep(const ra_fb* F, int nx, const double* xdot) {
  if (F->on && F->period == 0.0) memcpy(F->xdot, xdot, sizeof(double) * (size_t)nx);
}

/* ---------------------------------------------------------------- generated calls */
typedef struct {
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
} ra_work;

static int work_alloc(ra_work* wk) {
  casadi_int a1, r1, i1, w1, a2, r2, i2, w2, a3, r3, i3, w3;
  ropearm_ode_work(&a1, &r1, &i1, &w1);
  ropearm_outputs_work(&a2, &r2, &i2, &w2);
  ropearm_derived_work(&a3, &r3, &i3, &w3);
#define RA_MAX3(a, b, c) ((a) > (b) ? ((a) > (c) ? (a) : (c)) : ((b) > (c) ? (b) : (c)))
  casadi_int na = RA_MAX3(a1, a2, a3), nr = RA_MAX3(r1, r2, r3);
  casadi_int ni = RA_MAX3(i1, i2, i3), nw = RA_MAX3(w1, w2, w3);
#ifdef RA_WITH_JVP
  ropearm_ode_jvp_work(&a1, &r1, &i1, &w1);
  na = RA_MAX3(na, a1, 0);
  nr = RA_MAX3(nr, r1, 0);
  ni = RA_MAX3(ni, i1, 0);
  nw = RA_MAX3(nw, w1, 0);
#endif
  wk->arg = (const casadi_real**)malloc(sizeof(casadi_real*) * (size_t)(na + 1));
  wk->res = (casadi_real**)malloc(sizeof(casadi_real*) * (size_t)(nr + 1));
  wk->iw = (casadi_int*)malloc(sizeof(casadi_int) * (size_t)(ni + 1));
  wk->w = (casadi_real*)malloc(sizeof(casadi_real) * (size_t)(nw + 1));
  return (wk->arg && wk->res && wk->iw && wk->w) ? 0 : -1;
}

static void work_free(ra_work* wk) {
  free(wk->arg);
  free(wk->res);
  free(wk->iw);
  free(wk->w);
}

static void call4(int (*f)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int),
                  ra_work* wk, const double* x, const double* u, const double* p,
                  const double* d, double* out) {
  wk->arg[0] = x;
  wk->arg[1] = u;
  wk->arg[2] = p;
  wk->arg[3] = d;
  wk->res[0] = out;
  f(wk->arg, wk->res, wk->iw, wk->w, 0);
}

/* ---------------------------------------------------------------- public API */
int ropearm_n_x(void) { return (int)ropearm_ode_sparsity_out(0)[0]; }
int ropearm_n_u(void) { return (int)ropearm_ode_sparsity_in(1)[0]; }
int ropearm_n_p(void) { return (int)ropearm_ode_sparsity_in(2)[0]; }
int ropearm_n_d(void) { return (int)ropearm_ode_sparsity_in(3)[0]; }
int ropearm_n_y(void) { return (int)ropearm_outputs_sparsity_out(0)[0]; }

int ropearm_eval_derived(const double* p, double* d) {
  ra_work wk;
  if (work_alloc(&wk)) { work_free(&wk); return RA_LOOP_NOMEM; }
  wk.arg[0] = p;
  wk.res[0] = d;
  ropearm_derived(wk.arg, wk.res, wk.iw, wk.w, 0);
  work_free(&wk);
  return RA_LOOP_OK;
}

int ropearm_eval_ode(const double* x, const double* u, const double* p, const double* d,
                     double* xdot) {
  ra_work wk;
  if (work_alloc(&wk)) { work_free(&wk); return RA_LOOP_NOMEM; }
  call4(ropearm_ode, &wk, x, u, p, d, xdot);
  work_free(&wk);
  return RA_LOOP_OK;
}

int ropearm_eval_outputs(const double* x, const double* u, const double* p, const double* d,
                         double* y) {
  ra_work wk;
  if (work_alloc(&wk)) { work_free(&wk); return RA_LOOP_NOMEM; }
  call4(ropearm_outputs, &wk, x, u, p, d, y);
  work_free(&wk);
  return RA_LOOP_OK;
}

/* The same right-hand side evaluated n times (for benchmarks: no call overhead). */
int ropearm_repeat_ode(const double* x, const double* u, const double* p, const double* d,
                       double* xdot, long n) {
  ra_work wk;
  if (work_alloc(&wk)) { work_free(&wk); return RA_LOOP_NOMEM; }
  for (long i = 0; i < n; ++i) call4(ropearm_ode, &wk, x, u, p, d, xdot);
  work_free(&wk);
  return RA_LOOP_OK;
}

/* Inputs u at time t from a signal table (for checks and for the Python side). */
int ropearm_eval_inputs(const double* sig, long sig_len, long n_ropes, double t, double* u) {
  long* off = (long*)malloc(sizeof(long) * (size_t)(n_ropes + RA_LOOP_N_WRENCH));
  if (!off) return RA_LOOP_NOMEM;
  int bad = sig_index(sig, sig_len, n_ropes + RA_LOOP_N_WRENCH, off);
  if (!bad) inputs_at(sig, off, n_ropes, t, u);
  free(off);
  return bad ? RA_LOOP_BADSIGNAL : RA_LOOP_OK;
}

static void normalise_quaternion(double* x) {
  double n = sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]);
  for (int i = 3; i < 7; ++i) x[i] /= n;
}

/*
 * Write output sample s (time t, state x, its outputs, the drive command) and check the total
 * energy against energy_limit. The outputs' layout ends with kinetic, spring and rope energy
 * followed by linear momentum, angular momentum and the centre of mass (3 each): see
 * output_layout. With a digital law a sample due at t is taken here (from x).
 */
static int record_sample(ra_work* wk, const double* sig, const long* off, long n_ropes,
                         const ra_fb* F, const double* x, const double* p, const double* d,
                         double* u, double t, long s, double energy_limit, double* out_t,
                         double* out_x, double* out_y, double* out_drive, long* n_done,
                         double* t_stop) {
  const int nx = ropearm_n_x(), ny = ropearm_n_y();
  const int i_ke = ny - 12;
  inputs_at(sig, off, n_ropes, t, u);
  if (F->on) {
    if (F->period > 0.0) fb_sample(F, n_ropes, nx, t, x, u);
    fb_apply(F, n_ropes, nx, x, u);
  }
  double* y = out_y + s * ny;
  call4(ropearm_outputs, wk, x, u, p, d, y);
  out_t[s] = t;
  memcpy(out_x + s * nx, x, sizeof(double) * (size_t)nx);
  if (out_drive) memcpy(out_drive + s * n_ropes, u, sizeof(double) * (size_t)n_ropes);
  *n_done = s + 1;
  *t_stop = t;
  double energy = y[i_ke] + y[i_ke + 1] + y[i_ke + 2];
  if (!isfinite(energy)) return RA_LOOP_NONFINITE;
  return energy > energy_limit ? RA_LOOP_ENERGY : RA_LOOP_OK;
}

/*
 * Integrate with the explicit Runge-Kutta tableau (a: s x s row major, b, c) from state x at
 * time t0 with step dt. Writes n_out samples, each after `decim` steps: time to out_t,
 * state to out_x (n_x each), outputs to out_y (n_y each). x holds the last state on return.
 * Stops early with RA_LOOP_NONFINITE when the state stops being finite or RA_LOOP_ENERGY
 * when the total energy (kinetic + elastic, from the outputs) exceeds energy_limit; *n_done
 * is the number of samples written and *t_stop the time reached.
 */
int ropearm_integrate(const double* p, const double* d, double* x, double t0, double dt,
                      long n_out, long decim, const double* sig, long sig_len, long n_ropes,
                      const double* fb, long fb_len, double* fb_state, int stages,
                      const double* a, const double* b, const double* c, double energy_limit,
                      double* out_t, double* out_x, double* out_y, double* out_drive,
                      long* n_done, double* t_stop) {
  const int nx = ropearm_n_x(), nu = ropearm_n_u();
  int status = RA_LOOP_OK;
  *n_done = 0;
  *t_stop = t0;
  long* off = (long*)malloc(sizeof(long) * (size_t)(n_ropes + RA_LOOP_N_WRENCH));
  double* k = (double*)malloc(sizeof(double) * (size_t)(nx * stages));
  double* xs = (double*)malloc(sizeof(double) * (size_t)nx);
  double* u = (double*)malloc(sizeof(double) * (size_t)nu);
  ra_work wk;
  ra_fb F;
  int wk_bad = work_alloc(&wk);
  int fb_bad = fb_setup(fb, fb_len, fb_state, n_ropes, nx, &F);
  if (!off || !k || !xs || !u || wk_bad) {
    status = RA_LOOP_NOMEM;
    goto done;
  }
  if (fb_bad) {
    status = fb_bad;
    goto done;
  }
  if (sig_index(sig, sig_len, n_ropes + RA_LOOP_N_WRENCH, off)) {
    status = RA_LOOP_BADSIGNAL;
    goto done;
  }
  long step = 0;
  for (long s = 0; s < n_out; ++s) {
    for (long m = 0; m < decim; ++m, ++step) {
      double t = t0 + (double)step * dt;
      if (F.on && F.period > 0.0) {
        inputs_at(sig, off, n_ropes, t, u);
        fb_sample(&F, n_ropes, nx, t, x, u);
      }
      for (int i = 0; i < stages; ++i) {
        for (int j = 0; j < nx; ++j) {
          double acc = x[j];
          for (int l = 0; l < i; ++l) acc += dt * a[i * stages + l] * k[l * nx + j];
          xs[j] = acc;
        }
        inputs_at(sig, off, n_ropes, t + c[i] * dt, u);
        if (F.on) fb_apply(&F, n_ropes, nx, xs, u);
        call4(ropearm_ode, &wk, xs, u, p, d, k + i * nx);
        fb_keep(&F, nx, k + i * nx);
      }
      for (int j = 0; j < nx; ++j) {
        double acc = 0.0;
        for (int i = 0; i < stages; ++i) acc += b[i] * k[i * nx + j];
        x[j] += dt * acc;
      }
      normalise_quaternion(x);
      for (int j = 0; j < nx; ++j) {
        if (!isfinite(x[j])) {
          status = RA_LOOP_NONFINITE;
          *t_stop = t0 + (double)(step + 1) * dt;
          goto done;
        }
      }
    }
    status = record_sample(&wk, sig, off, n_ropes, &F, x, p, d, u, t0 + (double)step * dt, s,
                           energy_limit, out_t, out_x, out_y, out_drive, n_done, t_stop);
    if (status != RA_LOOP_OK) goto done;
  }
done:
  work_free(&wk);
  fb_free(&F);
  free(off);
  free(k);
  free(xs);
  free(u);
  return status;
}

#ifdef RA_WITH_JVP
/* ---------------------------------------------------------------- implicit midpoint */
/*
 * Implicit midpoint rule x1 = x0 + h f((x0 + x1) / 2, t + h / 2): A-stable and symmetric, no
 * numerical damping of the undamped rope modes (they are aliased, not amplified), quadratic
 * invariants kept exactly. Newton's method on R(y) = y - x0 - h f((x0 + y) / 2) with the
 * iteration matrix I - h/2 J, J = df/dx from the generated Jacobian-vector product (one
 * product per column). The LU factorisation is kept across steps while Newton converges
 * (contraction below newton_kappa) and refreshed otherwise: modified Newton.
 */
static void jvp_call(ra_work* wk, const double* x, const double* u, const double* p,
                     const double* d, const double* dx, double* out) {
  wk->arg[0] = x;
  wk->arg[1] = u;
  wk->arg[2] = p;
  wk->arg[3] = d;
  wk->arg[4] = dx;
  wk->res[0] = out;
  ropearm_ode_jvp(wk->arg, wk->res, wk->iw, wk->w, 0);
}

int ropearm_eval_jvp(const double* x, const double* u, const double* p, const double* d,
                     const double* dx, double* out) {
  ra_work wk;
  if (work_alloc(&wk)) { work_free(&wk); return RA_LOOP_NOMEM; }
  jvp_call(&wk, x, u, p, d, dx, out);
  work_free(&wk);
  return RA_LOOP_OK;
}

/* LU with partial pivoting of the n x n row-major matrix a, in place; 0 on success. */
static int lu_factor(double* a, int* piv, int n) {
  for (int k = 0; k < n; ++k) {
    int m = k;
    double best = fabs(a[k * n + k]);
    for (int i = k + 1; i < n; ++i) {
      double v = fabs(a[i * n + k]);
      if (v > best) { best = v; m = i; }
    }
    if (best == 0.0) return -1;
    piv[k] = m;
    if (m != k)
      for (int j = 0; j < n; ++j) {
        double t = a[k * n + j];
        a[k * n + j] = a[m * n + j];
        a[m * n + j] = t;
      }
    double inv = 1.0 / a[k * n + k];
    for (int i = k + 1; i < n; ++i) {
      double l = a[i * n + k] * inv;
      a[i * n + k] = l;
      if (l != 0.0)
        for (int j = k + 1; j < n; ++j) a[i * n + j] -= l * a[k * n + j];
    }
  }
  return 0;
}

/* Solve with the factors of lu_factor: rows were swapped whole, so P b first, then L, U. */
static void lu_solve(const double* a, const int* piv, int n, double* b) {
  for (int k = 0; k < n; ++k) {
    if (piv[k] != k) { double t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
  }
  for (int k = 0; k < n; ++k) {
    for (int i = k + 1; i < n; ++i) b[i] -= a[i * n + k] * b[k];
  }
  for (int i = n - 1; i >= 0; --i) {
    double s = b[i];
    for (int j = i + 1; j < n; ++j) s -= a[i * n + j] * b[j];
    b[i] = s / a[i * n + i];
  }
}

/* Iteration matrix I - h/2 J(x, u) factorised into lu. */
static int newton_matrix(ra_work* wk, const double* x, const double* u, const double* p,
                         const double* d, double h, int nx, double* lu, int* piv, double* e,
                         double* col) {
  for (int j = 0; j < nx; ++j) {
    memset(e, 0, sizeof(double) * (size_t)nx);
    e[j] = 1.0;
    jvp_call(wk, x, u, p, d, e, col);
    for (int i = 0; i < nx; ++i) lu[i * nx + j] = (i == j ? 1.0 : 0.0) - 0.5 * h * col[i];
  }
  return lu_factor(lu, piv, nx);
}

/*
 * Same contract as ropearm_integrate; stats[0] += Newton iterations, stats[1] += Jacobian
 * refreshes. Tolerance on every Newton update: |dx_i| <= atol + rtol |x_i|.
 */
int ropearm_integrate_implicit(const double* p, const double* d, double* x, double t0,
                               double dt, long n_out, long decim, const double* sig,
                               long sig_len, long n_ropes, const double* fb, long fb_len,
                               double* fb_state, double rtol, double atol, int max_iter,
                               double energy_limit, double* out_t, double* out_x,
                               double* out_y, double* out_drive, long* n_done, double* t_stop,
                               long* stats) {
  const int nx = ropearm_n_x(), nu = ropearm_n_u();
  int status = RA_LOOP_OK;
  *n_done = 0;
  *t_stop = t0;
  long* off = (long*)malloc(sizeof(long) * (size_t)(n_ropes + RA_LOOP_N_WRENCH));
  double* lu = (double*)malloc(sizeof(double) * (size_t)nx * (size_t)nx);
  int* piv = (int*)malloc(sizeof(int) * (size_t)nx);
  double* y = (double*)malloc(sizeof(double) * (size_t)nx * 5);
  double* u = (double*)malloc(sizeof(double) * (size_t)nu * 2);
  double* uff = u + nu;
  ra_work wk;
  ra_fb F;
  int wk_bad = work_alloc(&wk);
  int fb_bad = fb_setup(fb, fb_len, fb_state, n_ropes, nx, &F);
  int have_lu = 0;
  if (!off || !lu || !piv || !y || !u || wk_bad) { status = RA_LOOP_NOMEM; goto done; }
  if (fb_bad) { status = fb_bad; goto done; }
  if (sig_index(sig, sig_len, n_ropes + RA_LOOP_N_WRENCH, off)) {
    status = RA_LOOP_BADSIGNAL;
    goto done;
  }
  double* mid = y + nx;
  double* f = y + 2 * nx;
  double* r = y + 3 * nx;
  double* e = y + 4 * nx;
  long step = 0;
  for (long s = 0; s < n_out; ++s) {
    for (long m = 0; m < decim; ++m, ++step) {
      double t = t0 + (double)step * dt;
      if (F.on && F.period > 0.0) {
        inputs_at(sig, off, n_ropes, t, u);
        fb_sample(&F, n_ropes, nx, t, x, u);
      }
      inputs_at(sig, off, n_ropes, t + 0.5 * dt, u);
      if (F.on) {
        memcpy(uff, u, sizeof(double) * (size_t)nu);
        fb_apply(&F, n_ropes, nx, x, u); /* the law at the start: for the first matrix */
      }
      /* start from the last state: one exact-Jacobian step solves a linear problem */
      memcpy(y, x, sizeof(double) * (size_t)nx);
      int converged = 0;
      for (int attempt = 0; attempt < 2 && !converged; ++attempt) {
        if (!have_lu || attempt > 0) {
          for (int j = 0; j < nx; ++j) mid[j] = 0.5 * (x[j] + y[j]);
          if (newton_matrix(&wk, mid, u, p, d, dt, nx, lu, piv, e, r)) {
            status = RA_LOOP_NEWTON;
            goto fail;
          }
          have_lu = 1;
          stats[1] += 1;
        }
        double prev = HUGE_VAL;
        for (int it = 0; it < max_iter; ++it) {
          for (int j = 0; j < nx; ++j) mid[j] = 0.5 * (x[j] + y[j]);
          if (F.on) {
            memcpy(u, uff, sizeof(double) * (size_t)nu);
            fb_apply(&F, n_ropes, nx, mid, u);
          }
          call4(ropearm_ode, &wk, mid, u, p, d, f);
          fb_keep(&F, nx, f);
          for (int j = 0; j < nx; ++j) r[j] = -(y[j] - x[j] - dt * f[j]);
          lu_solve(lu, piv, nx, r);
          double worst = 0.0;
          for (int j = 0; j < nx; ++j) {
            y[j] += r[j];
            double ratio = fabs(r[j]) / (atol + rtol * fabs(y[j]));
            if (!(ratio <= worst)) worst = ratio; /* also catches NaN */
          }
          stats[0] += 1;
          if (worst <= 1.0) { converged = 1; break; }
          if (!isfinite(worst) || worst > 0.5 * prev) break; /* too slow: refresh J */
          prev = worst;
        }
      }
      if (!converged) { status = RA_LOOP_NEWTON; goto fail; }
      memcpy(x, y, sizeof(double) * (size_t)nx);
      normalise_quaternion(x);
      for (int j = 0; j < nx; ++j) {
        if (!isfinite(x[j])) { status = RA_LOOP_NONFINITE; goto fail; }
      }
    }
    status = record_sample(&wk, sig, off, n_ropes, &F, x, p, d, u, t0 + (double)step * dt, s,
                           energy_limit, out_t, out_x, out_y, out_drive, n_done, t_stop);
    if (status != RA_LOOP_OK) goto done;
  }
  goto done;
fail:
  *t_stop = t0 + (double)(step + 1) * dt;
done:
  work_free(&wk);
  fb_free(&F);
  free(off);
  free(lu);
  free(piv);
  free(y);
  free(u);
  return status;
}
#endif
