/* Loads an FMI 2 FMU binary with dlopen and runs a short co-simulation (valgrind test). */
#include <dlfcn.h>
#include <stdio.h>
#include <stdarg.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e; (void)n; (void)s; (void)c; (void)m; }
int main(int argc, char** argv) {
  void* h = dlopen(argv[1], RTLD_NOW);
  if (!h) return 2;
  fmi2InstantiateTYPE* inst = (fmi2InstantiateTYPE*)dlsym(h, "fmi2Instantiate");
  fmi2SetupExperimentTYPE* setup = (fmi2SetupExperimentTYPE*)dlsym(h, "fmi2SetupExperiment");
  fmi2EnterInitializationModeTYPE* enter = (fmi2EnterInitializationModeTYPE*)dlsym(h, "fmi2EnterInitializationMode");
  fmi2ExitInitializationModeTYPE* exitm = (fmi2ExitInitializationModeTYPE*)dlsym(h, "fmi2ExitInitializationMode");
  fmi2DoStepTYPE* step = (fmi2DoStepTYPE*)dlsym(h, "fmi2DoStep");
  fmi2GetFMUstateTYPE* gs = (fmi2GetFMUstateTYPE*)dlsym(h, "fmi2GetFMUstate");
  fmi2SetFMUstateTYPE* ss = (fmi2SetFMUstateTYPE*)dlsym(h, "fmi2SetFMUstate");
  fmi2FreeFMUstateTYPE* fs = (fmi2FreeFMUstateTYPE*)dlsym(h, "fmi2FreeFMUstate");
  fmi2TerminateTYPE* term = (fmi2TerminateTYPE*)dlsym(h, "fmi2Terminate");
  fmi2FreeInstanceTYPE* fr = (fmi2FreeInstanceTYPE*)dlsym(h, "fmi2FreeInstance");
  fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
  fmi2Component c = inst("v", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
  if (!c) return 3;
  setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
  enter(c);
  exitm(c);
  fmi2FMUstate st = NULL;
  for (int k = 0; k < 10; ++k) { if (step(c, k * 1e-3, 1e-3, fmi2True) != fmi2OK) return 4; }
  gs(c, &st);
  step(c, 1e-2, 1e-3, fmi2True);
  ss(c, st);
  fs(c, &st);
  if (step(c, 0.5, 1e-3, fmi2True) != fmi2Error) return 5;
  term(c);
  fr(c);
  dlclose(h);
  printf("ok\n");
  return 0;
}
