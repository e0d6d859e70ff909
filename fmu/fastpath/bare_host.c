/* Bare C host for the master benchmark (the limit: no Python in the process).
 *
 * Runs the feed-forward loop  x_des(t) = OFFSET + A sin(2 pi f t) -> controller FMU (x_des -> u) -> plant FMU (u_valve)
 * with the master's Gauss-Seidel order (set x_des, get u, set u_valve, doStep controller, doStep plant, get x),
 * all FMI 2.0 CS, through dlopen. Writes the recorded x and u ((n+1) x 2 doubles) to OUT.bin and prints
 * "us_per_step <best of REPEAT>".
 *
 * usage: bare_host CTRL.so CTRL_GUID CTRL_RES VR_XDES VR_U PLANT.so PLANT_GUID PLANT_RES VR_UVALVE VR_X
 *                  VR_INNER_LOOP H N A F OFFSET REPEAT OUT.bin
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e; (void)c;
    fprintf(stderr, "[%s] status %d: %s\n", n ? n : "", (int)s, m ? m : "");
}

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_;
    fmi2SetRealTYPE *set;
    fmi2GetRealTYPE *get;
    fmi2SetBooleanTYPE *setb;
    fmi2DoStepTYPE *step;
    fmi2FreeInstanceTYPE *free_;
    fmi2Component c;
} Fmu;

static int load(Fmu *f, const char *so) {
    void *lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen %s: %s\n", so, dlerror()); return 0; }
#define SYM(field, name) if (!(f->field = (void *)dlsym(lib, name))) { fprintf(stderr, "missing %s\n", name); return 0; }
    SYM(instantiate, "fmi2Instantiate") SYM(setup, "fmi2SetupExperiment") SYM(enter, "fmi2EnterInitializationMode")
    SYM(exit_, "fmi2ExitInitializationMode") SYM(set, "fmi2SetReal") SYM(get, "fmi2GetReal")
    SYM(setb, "fmi2SetBoolean") SYM(step, "fmi2DoStep") SYM(free_, "fmi2FreeInstance")
    return 1;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc != 19) { fprintf(stderr, "usage: see the header of bare_host.c\n"); return 2; }
    Fmu ctrl, plant;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    if (!load(&ctrl, argv[1]) || !load(&plant, argv[6])) return 1;
    fmi2ValueReference vr_xdes = atoi(argv[4]), vr_u = atoi(argv[5]), vr_uv = atoi(argv[9]), vr_x = atoi(argv[10]);
    fmi2ValueReference vr_inner = atoi(argv[11]);
    double h = atof(argv[12]), A = atof(argv[14]), F = atof(argv[15]), OFF = atof(argv[16]);
    long n = atol(argv[13]);
    int repeat = atoi(argv[17]);
    double *rec = malloc(sizeof(double) * 2 * (n + 1)), best = 1e300;
    for (int r = 0; r < repeat; r++) {
        ctrl.c = ctrl.instantiate("ctrl", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
        plant.c = plant.instantiate("plant", fmi2CoSimulation, argv[7], argv[8], &cb, fmi2False, fmi2False);
        if (!ctrl.c || !plant.c) { fprintf(stderr, "instantiate failed\n"); return 1; }
        fmi2Boolean off = fmi2False;
        ctrl.setup(ctrl.c, fmi2False, 0, 0.0, fmi2False, 0);
        plant.setup(plant.c, fmi2False, 0, 0.0, fmi2False, 0);
        if (plant.setb(plant.c, &vr_inner, 1, &off) > fmi2Warning) { fprintf(stderr, "inner_loop\n"); return 1; }
        ctrl.enter(ctrl.c); ctrl.exit_(ctrl.c);
        plant.enter(plant.c); plant.exit_(plant.c);
        double x = 0.0, u = 0.0, xd;
        plant.get(plant.c, &vr_x, 1, &x);
        double t0 = now();
        for (long k = 0; k <= n; k++) {
            double t = k * h;
            xd = OFF + A * sin(6.283185307179586 * F * t);
            if (ctrl.set(ctrl.c, &vr_xdes, 1, &xd) > fmi2Warning || ctrl.get(ctrl.c, &vr_u, 1, &u) > fmi2Warning ||
                plant.set(plant.c, &vr_uv, 1, &u) > fmi2Warning) { fprintf(stderr, "set/get failed at %ld\n", k); return 1; }
            rec[2 * k] = x;
            rec[2 * k + 1] = u;
            if (k == n) break;
            if (ctrl.step(ctrl.c, t, h, fmi2True) > fmi2Warning || plant.step(plant.c, t, h, fmi2True) > fmi2Warning ||
                plant.get(plant.c, &vr_x, 1, &x) > fmi2Warning) { fprintf(stderr, "step failed at %ld\n", k); return 1; }
        }
        double dt = (now() - t0) / n;
        if (dt < best) best = dt;
        ctrl.free_(ctrl.c);
        plant.free_(plant.c);
    }
    FILE *f = fopen(argv[18], "wb");
    if (!f) return 1;
    fwrite(rec, sizeof(double), 2 * (n + 1), f);
    fclose(f);
    printf("us_per_step %.6f\n", best * 1e6);
    return 0;
}
