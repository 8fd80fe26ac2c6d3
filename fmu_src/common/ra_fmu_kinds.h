/*
 * Kinds of the FMU's variables: the `kind` of every RaVar in the generated
 * ra_model_config.h, i.e. which slot of the core (ra_fmu.c) a value reference maps to;
 * and the codes of the FMU's integration methods (the integer parameter `method`).
 * These enums are the one definition: ropearm/fmu/variables.py reads the kinds from here at
 * import, ropearm/fmu/build.py the method codes (checked against ropearm.enums.FmuMethodCode).
 * Keep one `NAME = value, comment` entry per line.
 */
#ifndef RA_FMU_KINDS_H
#define RA_FMU_KINDS_H

typedef enum {
  K_TIME = 0,    /* the independent variable (FMI 3 only), s */
  K_P = 1,       /* one model parameter p[index] */
  K_P_RANGE = 2, /* index2 model parameters from p[index], all set to the same value */
  K_X0 = 3,      /* one entry of the initial state x0[index] */
  K_INPUT = 4,   /* one input channel u[index] */
  K_STATE = 5,   /* one entry of the current state x[index] */
  K_Y = 6,       /* one output y[index] */
  K_Y_SUM = 7,   /* the sum of the outputs y[index] + y[index2] */
  K_Y_QUAT = 8,  /* quaternion component index2 of the rotation matrix at y[index] */
  K_STEP = 9,    /* the internal integration step, s */
  K_METHOD = 10  /* the integration method (integer: a code of RaMethod) */
} RaVarKind;

/* The integration methods of the FMU: RA_METHOD_<NAME> (NAME of ropearm.enums.FmuMethodCode),
 * the comment the method's name in ropearm (ropearm.enums.FmuMethod). */
typedef enum {
  RA_METHOD_RK4 = 0,              /* rk4 */
  RA_METHOD_IMPLICIT_MIDPOINT = 1 /* implicit-midpoint */
} RaMethod;

#endif
