/*
 * ropearm FMU core (see ra_fmu.h). Uses the compiled ropearm loop (ropearm_loop.c, its API
 * and status codes in ropearm_loop.h), the variable kinds of ra_fmu_kinds.h and the
 * generated model configuration (ra_model_config.h).
 *
 * Internal time grid: t_k = t_start + k * h (h = the internal step parameter). A
 * communication step that is a whole multiple of h (to 1e-9 relative) advances k, so the
 * results do not depend on the communication grid. Another step length is integrated in
 * equal substeps no longer than h; from then on the internal grid follows the communication
 * points (a warning is logged once).
 */
#include "ra_fmu.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ra_fmu_kinds.h"
#include "ra_model_config.h"
/* the compiled loop (ropearm_loop.c): its implicit method only in FMUs built with it */
#if RA_HAS_JVP && !defined(RA_WITH_JVP)
#define RA_WITH_JVP 1
#endif
#include "ropearm_loop.h"

#define RA_SIG_LEN (RA_NROPES * 5 + RA_LOOP_N_WRENCH * 5)
#define RA_STATE_MAGIC 0x4d465241u /* "ARFM" */
#define RA_STATE_VERSION 2u

struct RaFmu {
  char name[128];
  RaLogger logger;
  void* env;
  int logging_on;
  uint64_t token_hash;
  double p[RA_NP], d[RA_ND], x[RA_NX], x0[RA_NX], u_set[RA_NU], y[RA_NY];
  double u_der[RA_NU];      /* first derivatives of the inputs (1/s x unit), see below */
  double t_start, t;       /* start time, current time (s) */
  long long k;             /* steps on the internal grid since t_start */
  int on_grid;             /* t == t_start + k h */
  double h;                /* internal step (s) */
  int method;              /* a RaMethod (ra_fmu_kinds.h) */
  int y_dirty, d_dirty;
  int terminated;
  int warned_grid;
  double energy_limit;
  double sig[RA_SIG_LEN];
  double out_t[1], out_x[RA_NX], out_y[RA_NY];
};

static uint64_t fnv1a(const char* s) {
  uint64_t h = 1469598103934665603ull;
  for (; *s; ++s) h = (h ^ (unsigned char)*s) * 1099511628211ull;
  return h;
}

void ra_log(const RaFmu* m, RaStatus status, const char* fmt, ...) {
  if (!m || !m->logger) return;
  if (status == RA_OK && !m->logging_on) return;
  static const char* const cats[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                     "logStatusError", "logStatusFatal"};
  char buf[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  m->logger(m->env, m->name, status, cats[status], buf);
}

const char* ra_instance_name(const RaFmu* m) { return m ? m->name : "?"; }

static void load_defaults(RaFmu* m) {
  memcpy(m->p, RA_P_DEFAULT, sizeof m->p);
  memcpy(m->x0, RA_X0_DEFAULT, sizeof m->x0);
  memcpy(m->x, RA_X0_DEFAULT, sizeof m->x);
  memset(m->u_set, 0, sizeof m->u_set);
  memset(m->u_der, 0, sizeof m->u_der);
  for (int r = 0; r < RA_NROPES; ++r) m->u_set[r] = RA_DRIVE_DEFAULT[r];
  m->h = RA_STEP_DEFAULT;
  m->method = RA_METHOD_DEFAULT;
  m->t_start = m->t = 0.0;
  m->k = 0;
  m->on_grid = 1;
  m->y_dirty = m->d_dirty = 1;
  m->terminated = 0;
  m->warned_grid = 0;
  m->energy_limit = HUGE_VAL;
}

RaFmu* ra_new(const char* instance_name, const char* token, RaLogger logger, void* env,
              int logging_on) {
  if (!token || strcmp(token, RA_TOKEN) != 0) {
    if (logger)
      logger(env, instance_name ? instance_name : "?", RA_ERROR, "logStatusError",
             "instantiation token (GUID) does not match this FMU's modelDescription.xml");
    return NULL;
  }
  RaFmu* m = (RaFmu*)calloc(1, sizeof(RaFmu));
  if (!m) return NULL;
  snprintf(m->name, sizeof m->name, "%s", instance_name ? instance_name : "ropearm");
  m->logger = logger;
  m->env = env;
  m->logging_on = logging_on;
  m->token_hash = fnv1a(RA_TOKEN);
  load_defaults(m);
  return m;
}

void ra_free(RaFmu* m) { free(m); }
void ra_set_logging(RaFmu* m, int on) { m->logging_on = on; }
double ra_time(const RaFmu* m) { return m->t; }
int ra_terminated(const RaFmu* m) { return m->terminated; }

RaStatus ra_reset(RaFmu* m) {
  load_defaults(m);
  return RA_OK;
}

RaStatus ra_setup(RaFmu* m, double start_time, int has_stop, double stop_time) {
  if (!isfinite(start_time) || (has_stop && !(stop_time >= start_time))) {
    ra_log(m, RA_ERROR, "start time %g / stop time %g are not a valid interval", start_time,
           stop_time);
    return RA_ERROR;
  }
  m->t_start = m->t = start_time;
  m->k = 0;
  return RA_OK;
}

static RaStatus refresh(RaFmu* m) {
  if (m->d_dirty) {
    if (ropearm_eval_derived(m->p, m->d) != RA_LOOP_OK) return RA_FATAL;
    m->d_dirty = 0;
    m->y_dirty = 1;
  }
  if (m->y_dirty) {
    double u[RA_NU];
    memcpy(u, m->u_set, sizeof u);
#if RA_VARIANT_RIGID
    for (int r = 0; r < RA_NROPES; ++r) u[RA_NROPES + r] = 0.0;
#endif
    if (ropearm_eval_outputs(m->x, u, m->p, m->d, m->y) != RA_LOOP_OK) return RA_FATAL;
    m->y_dirty = 0;
  }
  return RA_OK;
}

static double energy_of(const double* y) {
  return y[RA_Y_KINETIC] + y[RA_Y_KINETIC + 1] + y[RA_Y_KINETIC + 2];
}

RaStatus ra_exit_initialization(RaFmu* m) {
  memcpy(m->x, m->x0, sizeof m->x);
  double qn = sqrt(m->x[3] * m->x[3] + m->x[4] * m->x[4] + m->x[5] * m->x[5] +
                   m->x[6] * m->x[6]);
  if (!(qn > 1e-12)) {
    ra_log(m, RA_ERROR, "x0.quaternion must have a norm > 0");
    return RA_ERROR;
  }
  for (int i = 3; i < 7; ++i) m->x[i] /= qn;
  m->d_dirty = 1;
  m->y_dirty = 1;
  RaStatus s = refresh(m);
  if (s != RA_OK) return s;
  double e0 = fabs(energy_of(m->y));
  m->energy_limit = RA_ENERGY_LIMIT_FACTOR * (e0 > 1.0 ? e0 : 1.0);
  return RA_OK;
}

static const RaVar* find_var(unsigned int vr) {
  /* value references are 0..RA_N_VARS-1 in table order */
  if (vr >= RA_N_VARS) return NULL;
  return &RA_VARS[vr];
}

static void quat_from_matrix(const double* r, double* q) {
  /* r row major, body to world; q = (w, x, y, z), w >= 0 */
  double tr = r[0] + r[4] + r[8];
  if (tr > 0) {
    double s = 2.0 * sqrt(tr + 1.0);
    q[0] = 0.25 * s;
    q[1] = (r[7] - r[5]) / s;
    q[2] = (r[2] - r[6]) / s;
    q[3] = (r[3] - r[1]) / s;
  } else {
    int i = (r[0] >= r[4] && r[0] >= r[8]) ? 0 : (r[4] >= r[8] ? 1 : 2);
    int j = (i + 1) % 3, k = (i + 2) % 3;
    double s = 2.0 * sqrt(1.0 + r[i * 4] - r[j * 4] - r[k * 4]);
    q[0] = (r[k * 3 + j] - r[j * 3 + k]) / s;
    q[1 + i] = 0.25 * s;
    q[1 + j] = (r[j * 3 + i] + r[i * 3 + j]) / s;
    q[1 + k] = (r[k * 3 + i] + r[i * 3 + k]) / s;
  }
  if (q[0] < 0)
    for (int n = 0; n < 4; ++n) q[n] = -q[n];
}

RaStatus ra_get_float64(RaFmu* m, unsigned int vr, double* value) {
  const RaVar* v = find_var(vr);
  if (!v || v->kind == K_METHOD) {
    ra_log(m, RA_ERROR, "value reference %u is not a Float64 variable of this FMU", vr);
    return RA_ERROR;
  }
  switch (v->kind) {
    case K_TIME: *value = m->t; return RA_OK;
    case K_P: case K_P_RANGE: *value = m->p[v->index]; return RA_OK;
    case K_X0: *value = m->x0[v->index]; return RA_OK;
    case K_INPUT: *value = m->u_set[v->index]; return RA_OK;
    case K_STATE: *value = m->x[v->index]; return RA_OK;
    case K_STEP: *value = m->h; return RA_OK;
    default: break;
  }
  RaStatus s = refresh(m);
  if (s != RA_OK) return s;
  if (v->kind == K_Y) *value = m->y[v->index];
  else if (v->kind == K_Y_SUM) *value = m->y[v->index] + m->y[v->index2];
  else {
    double q[4] = {1, 0, 0, 0};
    quat_from_matrix(m->y + v->index, q);
    *value = q[v->index2];
  }
  return RA_OK;
}

RaStatus ra_set_float64(RaFmu* m, unsigned int vr, double value, int stepping) {
  const RaVar* v = find_var(vr);
  if (!v || v->kind == K_METHOD || v->kind == K_TIME || v->kind == K_STATE ||
      v->kind == K_Y || v->kind == K_Y_SUM || v->kind == K_Y_QUAT) {
    ra_log(m, RA_ERROR, "value reference %u cannot be set", vr);
    return RA_ERROR;
  }
  if (stepping && !(v->kind == K_INPUT || v->tunable)) {
    ra_log(m, RA_ERROR, "%s is a fixed parameter; it can only be set before initialization",
           v->name);
    return RA_ERROR;
  }
  if (!isfinite(value) || value < v->min || value > v->max) {
    ra_log(m, RA_ERROR, "%s = %g is out of its range [%g, %g]", v->name, value, v->min,
           v->max);
    return RA_ERROR;
  }
  switch (v->kind) {
    case K_P: m->p[v->index] = value; m->d_dirty = 1; break;
    case K_P_RANGE:
      for (int i = 0; i < v->index2; ++i) m->p[v->index + i] = value;
      m->d_dirty = 1;
      break;
    case K_X0: m->x0[v->index] = value; if (!stepping) m->x[v->index] = value; break;
    case K_INPUT: m->u_set[v->index] = value; break;
    case K_STEP: m->h = value; break;
    default: break;
  }
  m->y_dirty = 1;
  return RA_OK;
}

RaStatus ra_get_int(RaFmu* m, unsigned int vr, long long* value) {
  const RaVar* v = find_var(vr);
  if (!v || v->kind != K_METHOD) {
    ra_log(m, RA_ERROR, "value reference %u is not an integer variable", vr);
    return RA_ERROR;
  }
  *value = m->method;
  return RA_OK;
}

RaStatus ra_set_int(RaFmu* m, unsigned int vr, long long value, int stepping) {
  const RaVar* v = find_var(vr);
  if (!v || v->kind != K_METHOD) {
    ra_log(m, RA_ERROR, "value reference %u is not an integer variable", vr);
    return RA_ERROR;
  }
  if (stepping) {
    ra_log(m, RA_ERROR, "method is a fixed parameter; set it before initialization");
    return RA_ERROR;
  }
  if (value < (long long)v->min || value > (long long)v->max) {
    ra_log(m, RA_ERROR, "method = %lld is out of its range [%g, %g]%s", value, v->min, v->max,
           RA_HAS_JVP ? "" : " (this FMU was built without the implicit method)");
    return RA_ERROR;
  }
  m->method = (int)value;
  return RA_OK;
}

static void linear_signal(double* s, double t0, double value, double slope) {
  s[0] = RA_SIGNAL_LINEAR; s[1] = 3.0; s[2] = t0; s[3] = value; s[4] = slope;
}

/* Every input over a communication step from t0: its value plus its first derivative times
   (t - t0) (FMI 2 canInterpolateInputs). The reel-in rate input l_drive_rate IS the
   derivative of l_drive: fmi2SetRealInputDerivatives on l_drive writes it. */
static void build_signals(RaFmu* m, double t0) {
  double* s = m->sig;
  for (int r = 0; r < RA_NROPES; ++r, s += 5)
#if RA_VARIANT_RIGID
    linear_signal(s, t0, m->u_set[r], m->u_der[r]);
#else
    linear_signal(s, t0, m->u_set[r], m->u_set[RA_NROPES + r]);
#endif
  for (int c = 0; c < RA_LOOP_N_WRENCH; ++c, s += 5)
    linear_signal(s, t0, m->u_set[2 * RA_NROPES + c], m->u_der[2 * RA_NROPES + c]);
}

static const RaVar* find_input(int index) {
  for (int i = 0; i < RA_N_VARS; ++i)
    if (RA_VARS[i].kind == K_INPUT && RA_VARS[i].index == index) return &RA_VARS[i];
  return NULL;
}

RaStatus ra_set_input_derivative(RaFmu* m, unsigned int vr, int order, double value) {
  const RaVar* v = vr < RA_N_VARS ? &RA_VARS[vr] : NULL;
  if (!v || v->kind != K_INPUT) {
    ra_log(m, RA_ERROR, "value reference %u is not an input: no input derivative", vr);
    return RA_ERROR;
  }
  if (order != 1) {
    ra_log(m, RA_ERROR, "%s: input derivatives of order %d are not supported (only 1: "
           "first-order interpolation)", v->name, order);
    return RA_ERROR;
  }
  if (!isfinite(value)) {
    ra_log(m, RA_ERROR, "%s: the input derivative must be finite, got %g", v->name, value);
    return RA_ERROR;
  }
#if !RA_VARIANT_RIGID
  if (v->index >= RA_NROPES && v->index < 2 * RA_NROPES) {
    ra_log(m, RA_ERROR, "%s is itself the derivative of an l_drive input: it has none",
           v->name);
    return RA_ERROR;
  }
  if (v->index < RA_NROPES) { /* the l_drive_rate input, with its range */
    const RaVar* rate = find_input(RA_NROPES + v->index);
    if (rate && (value < rate->min || value > rate->max)) {
      ra_log(m, RA_ERROR, "%s: derivative %g m/s is out of the range [%g, %g] of %s", v->name,
             value, rate->min, rate->max, rate->name);
      return RA_ERROR;
    }
    m->u_set[RA_NROPES + v->index] = value;
    m->y_dirty = 1;
    return RA_OK;
  }
#endif
  m->u_der[v->index] = value;
  return RA_OK;
}

/* the loop's text of a status (RA_LOOP_STATUS_TEXT: generated from ropearm_loop.h) */
static const char* status_text(int status) {
  if (status > RA_LOOP_OK && status < RA_LOOP_N_STATUS) return RA_LOOP_STATUS_TEXT[status];
  return "solver failure";
}

RaStatus ra_do_step(RaFmu* m, double t, double h) {
  if (m->terminated) {
    ra_log(m, RA_ERROR, "the simulation was terminated at t = %g s", m->t);
    return RA_ERROR;
  }
  if (!(h > 0.0) || !isfinite(h)) {
    ra_log(m, RA_ERROR, "communication step size must be > 0, got %g", h);
    return RA_ERROR;
  }
  double tol = 1e-9 * (fabs(m->t) > 1.0 ? fabs(m->t) : 1.0);
  if (!(fabs(t - m->t) <= tol)) {
    ra_log(m, RA_ERROR, "communication point %.17g s does not match the FMU time %.17g s", t,
           m->t);
    return RA_ERROR;
  }
  RaStatus s = refresh(m);
  if (s != RA_OK) return s;
  double n_real = h / m->h;
  long n = (long)llround(n_real);
  double step = m->h;
  int aligned = n >= 1 && fabs((double)n * m->h - h) <= 1e-9 * h && m->on_grid;
  if (!aligned) {
    n = (long)ceil(n_real - 1e-9);
    if (n < 1) n = 1;
    step = h / (double)n;
    if (!m->warned_grid) {
      ra_log(m, RA_WARNING, "communication step %g s is not a whole multiple of the internal "
             "step %g s: integrating %ld equal substeps of %g s; results now depend on the "
             "communication grid", h, m->h, n, step);
      m->warned_grid = 1;
    }
  }
  double t0 = m->on_grid && aligned ? m->t_start + (double)m->k * m->h : m->t;
  double x_before[RA_NX];
  memcpy(x_before, m->x, sizeof x_before);
  build_signals(m, t0);
  long done = 0;
  double t_stop = t0;
  int status;
#if RA_HAS_JVP
  if (m->method == RA_METHOD_IMPLICIT_MIDPOINT) {
    long stats[2] = {0, 0};
    status = ropearm_integrate_implicit(m->p, m->d, m->x, t0, step, 1, n, m->sig, RA_SIG_LEN,
                                        RA_NROPES, NULL, 0, NULL, 1e-10, 1e-10, 8,
                                        m->energy_limit, m->out_t, m->out_x, m->out_y, NULL,
                                        &done, &t_stop, stats);
  } else
#endif
  {
    status = ropearm_integrate(m->p, m->d, m->x, t0, step, 1, n, m->sig, RA_SIG_LEN,
                               RA_NROPES, NULL, 0, NULL, 4, RA_RK4_A, RA_RK4_B, RA_RK4_C,
                               m->energy_limit, m->out_t, m->out_x, m->out_y, NULL, &done,
                               &t_stop);
  }
  if (status != RA_LOOP_OK || done != 1) {
    memcpy(m->x, x_before, sizeof x_before);
    m->terminated = 1;
    m->y_dirty = 1;
    ra_log(m, RA_DISCARD, "the step from t = %g s diverged near t = %g s (%s); internal step "
           "%g s, decrease it (RK4 bound: see modelDescription)", m->t, t_stop,
           status_text(status), step);
    return RA_DISCARD;
  }
  memcpy(m->y, m->out_y, sizeof m->y);
  m->y_dirty = 0;
  if (aligned) {
    m->k += n;
    m->t = m->t_start + (double)m->k * m->h;
  } else {
    m->on_grid = 0;
    m->t = t + h;
  }
  return RA_OK;
}

/* ---------------------------------------------------------------- FMU state blob */
typedef struct {
  uint32_t magic, version;
  uint64_t token_hash;
  uint32_t nx, nu, np, nd, ny, user_state;
  double t_start, t, h, energy_limit;
  int64_t k;
  int32_t on_grid, method, terminated, warned_grid;
} RaStateHeader;

size_t ra_state_size(const RaFmu* m) {
  (void)m;
  return sizeof(RaStateHeader) + sizeof(double) * (size_t)(3 * RA_NX + 2 * RA_NU + RA_NP +
                                                           RA_ND + RA_NY);
}

void ra_state_write(const RaFmu* m, int user_state, unsigned char* out) {
  RaStateHeader hd;
  memset(&hd, 0, sizeof hd);
  hd.magic = RA_STATE_MAGIC;
  hd.version = RA_STATE_VERSION;
  hd.token_hash = m->token_hash;
  hd.nx = RA_NX; hd.nu = RA_NU; hd.np = RA_NP; hd.nd = RA_ND; hd.ny = RA_NY;
  hd.user_state = (uint32_t)user_state;
  hd.t_start = m->t_start; hd.t = m->t; hd.h = m->h; hd.energy_limit = m->energy_limit;
  hd.k = m->k; hd.on_grid = m->on_grid; hd.method = m->method; hd.terminated = m->terminated;
  hd.warned_grid = m->warned_grid;
  memcpy(out, &hd, sizeof hd);
  unsigned char* p = out + sizeof hd;
#define RA_PUT(a) memcpy(p, (a), sizeof(a)); p += sizeof(a)
  RA_PUT(m->x); RA_PUT(m->x0); RA_PUT(m->out_x); RA_PUT(m->u_set); RA_PUT(m->u_der);
  RA_PUT(m->p); RA_PUT(m->d); RA_PUT(m->y);
#undef RA_PUT
}

RaStatus ra_state_read(RaFmu* m, const unsigned char* in, size_t size, int* user_state) {
  RaStateHeader hd;
  if (size != ra_state_size(m)) {
    ra_log(m, RA_ERROR, "FMU state has %zu bytes, expected %zu", size, ra_state_size(m));
    return RA_ERROR;
  }
  memcpy(&hd, in, sizeof hd);
  if (hd.magic != RA_STATE_MAGIC || hd.version != RA_STATE_VERSION ||
      hd.token_hash != m->token_hash || hd.nx != RA_NX || hd.nu != RA_NU || hd.np != RA_NP ||
      hd.nd != RA_ND || hd.ny != RA_NY) {
    ra_log(m, RA_ERROR, "FMU state was not saved by this FMU (or by another version)");
    return RA_ERROR;
  }
  m->t_start = hd.t_start; m->t = hd.t; m->h = hd.h; m->energy_limit = hd.energy_limit;
  m->k = hd.k; m->on_grid = hd.on_grid; m->method = hd.method; m->terminated = hd.terminated;
  m->warned_grid = hd.warned_grid;
  const unsigned char* p = in + sizeof hd;
#define RA_GET(a) memcpy((a), p, sizeof(a)); p += sizeof(a)
  RA_GET(m->x); RA_GET(m->x0); RA_GET(m->out_x); RA_GET(m->u_set); RA_GET(m->u_der);
  RA_GET(m->p); RA_GET(m->d); RA_GET(m->y);
#undef RA_GET
  m->d_dirty = 0;
  m->y_dirty = 0;
  *user_state = (int)hd.user_state;
  return RA_OK;
}
