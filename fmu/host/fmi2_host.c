/* Plain C host for FMI 2.0 Co-Simulation FMUs (no Python, no FMI library): dlopen + the fmi2 calls.
 *
 * usage: fmi2_host BINARY GUID RESOURCE_URI T0 H NSTEPS REPEAT IN_VRS OUT_VRS INPUT.bin OUTPUT.bin [r:VR=VAL|b:VR=0/1]...
 *   IN_VRS / OUT_VRS: comma-separated Real value references ("-" for none)
 *   INPUT.bin: NSTEPS x n_in doubles (row k held over [t_k, t_k + H)); OUTPUT.bin: (NSTEPS + 1) x n_out doubles,
 *   row 0 after initialisation (with row 0 of the inputs set), row k + 1 after doStep k.
 * Per repetition the instance is reset and re-initialised; stdout gets "us_per_step <min over repetitions>"
 * for the stepping loop (set inputs + doStep + get outputs). Exit 1 on any non-OK status (message on stderr).
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat, fmi2String msg, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s (status %d): ", cat ? cat : "", name ? name : "", (int)st);
    va_start(ap, msg);
    vfprintf(stderr, msg, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static int parse_vrs(const char *s, fmi2ValueReference *out, int max) {
    int n = 0;
    char *buf, *tok, *save = NULL;
    if (!strcmp(s, "-")) return 0;
    buf = strdup(s);
    for (tok = strtok_r(buf, ",", &save); tok && n < max; tok = strtok_r(NULL, ",", &save))
        out[n++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    free(buf);
    return n;
}

#define LOAD(name)                                                                 \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                            \
    if (!name) { fprintf(stderr, "missing symbol %s\n", #name); return 1; }
#define CHECK(call, what)                                                          \
    if ((call) != fmi2OK) {                                                        \
        if (k < 0) fprintf(stderr, "%s failed during setup\n", what);             \
        else fprintf(stderr, "%s failed at step %ld\n", what, k);                 \
        return 1;                                                                  \
    }

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    fmi2ValueReference vin[256], vout[256];
    int nin, nout, rep, i;
    long n, k = -1;
    double t0, h, best = 1e300;
    double *u, *y;
    FILE *f;
    void *lib;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    if (argc < 12) { fprintf(stderr, "usage: see the header of fmi2_host.c\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 1; }
    {
        LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2SetBoolean) LOAD(fmi2GetReal) LOAD(fmi2DoStep)
        LOAD(fmi2Terminate) LOAD(fmi2FreeInstance) LOAD(fmi2Reset)
        t0 = atof(argv[4]); h = atof(argv[5]); n = atol(argv[6]); rep = atoi(argv[7]);
        nin = parse_vrs(argv[8], vin, 256); nout = parse_vrs(argv[9], vout, 256);
        u = (double *)calloc((size_t)(n * nin + 1), sizeof(double));
        y = (double *)calloc((size_t)((n + 1) * nout + 1), sizeof(double));
        f = fopen(argv[10], "rb");
        if (!f || fread(u, sizeof(double), (size_t)(n * nin), f) != (size_t)(n * nin)) {
            fprintf(stderr, "cannot read %ld x %d inputs from %s\n", n, nin, argv[10]);
            return 2;
        }
        fclose(f);
        c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 1; }
        if (rep < 1) rep = 1;
        for (int r = 0; r < rep; r++) {
            double t, tic;
            if (r > 0) CHECK(fmi2Reset(c), "fmi2Reset");
            CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, t0, fmi2False, 0.0), "fmi2SetupExperiment");
            for (i = 12; i < argc; i++) {
                fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[i] + 2, NULL, 10);
                const char *eq = strchr(argv[i], '=');
                if (!eq) { fprintf(stderr, "bad parameter argument %s\n", argv[i]); return 2; }
                if (argv[i][0] == 'b') {
                    fmi2Boolean b = atoi(eq + 1) ? fmi2True : fmi2False;
                    CHECK(fmi2SetBoolean(c, &vr, 1, &b), argv[i]);
                } else {
                    fmi2Real v = atof(eq + 1);
                    CHECK(fmi2SetReal(c, &vr, 1, &v), argv[i]);
                }
            }
            CHECK(fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode");
            if (n > 0 && nin) CHECK(fmi2SetReal(c, vin, nin, u), "fmi2SetReal");
            CHECK(fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode");
            if (nout) CHECK(fmi2GetReal(c, vout, nout, y), "fmi2GetReal");
            tic = now();
            for (k = 0; k < n; k++) {
                t = t0 + k * h;
                if (nin) CHECK(fmi2SetReal(c, vin, nin, u + k * nin), "fmi2SetReal");
                CHECK(fmi2DoStep(c, t, h, fmi2True), "fmi2DoStep");
                if (nout) CHECK(fmi2GetReal(c, vout, nout, y + (k + 1) * nout), "fmi2GetReal");
            }
            t = (now() - tic) / (n > 0 ? n : 1) * 1e6;
            if (t < best) best = t;
            k = -1;
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
        f = fopen(argv[11], "wb");
        if (!f || fwrite(y, sizeof(double), (size_t)((n + 1) * nout), f) != (size_t)((n + 1) * nout)) {
            fprintf(stderr, "cannot write %s\n", argv[11]);
            return 1;
        }
        fclose(f);
        printf("us_per_step %.6f\n", best);
    }
    return 0;
}
