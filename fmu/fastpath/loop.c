/* The master's compiled fast path: the same per-step program as the Python loop (lsffc_cosim.cosim.program.Program),
 * run in C over the FMU instances the Python side created, calling fmi2SetReal / fmi2DoStep / fmi2GetReal (or their
 * FMI 3.0 forms, Comp.fmi == 3) through the function pointers of the loaded FMU libraries (no Python, no allocation
 * per step).
 *
 * Values live in one array V (slots): the outputs each component publishes (contiguous per component, so one
 * fmi2GetReal fills them), the external inputs of the current step, and per-component input buffers.
 * Built at run time with gcc (lsffc_cosim.cosim.fastpath) and loaded with ctypes.
 */
#include <math.h>
#include <stddef.h>

/* A status that ends the run: above Warning, or any number outside the standard (negative ones included). */
#define FAILED(st) ((st) > 1 || (st) < 0)
/* A failure code of the sync/exchange helpers: which call (1 set, 2 doStep, 3 get) and the status as it was. */
#define CODE(which, st) (((which) << 24) | ((st) & 0xFFFFFF))

typedef void *fmi2Component;
typedef int (*SetRealF)(fmi2Component, const unsigned int *, size_t, const double *);
typedef int (*GetRealF)(fmi2Component, const unsigned int *, size_t, double *);
typedef int (*DoStepF)(fmi2Component, double, double, int);

typedef struct {
    fmi2Component inst;
    SetRealF set;
    GetRealF get;
    DoStepF step;
    int n_in, n_out;
    const unsigned int *vr_in, *vr_out;
    int in_slot, out_slot; /* first slot of the input buffer / published outputs in V */
    int rate;
    int fmi;               /* 2 or 3: which signatures set/get/step have */
} Comp;

typedef int (*Set3F)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*Get3F)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*Step3F)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

static int comp_set(const Comp *c, const double *v) {
    if (c->fmi == 3) return ((Set3F)(void *)c->set)(c->inst, c->vr_in, (size_t)c->n_in, v, (size_t)c->n_in);
    return c->set(c->inst, c->vr_in, (size_t)c->n_in, v);
}

static int comp_get(const Comp *c, double *v) {
    if (c->fmi == 3) return ((Get3F)(void *)c->get)(c->inst, c->vr_out, (size_t)c->n_out, v, (size_t)c->n_out);
    return c->get(c->inst, c->vr_out, (size_t)c->n_out, v);
}

static int comp_step(const Comp *c, double t, double h) {
    if (c->fmi == 3) {
        _Bool ev = 0, term = 0, early = 0;
        double last = 0.0;
        int st = ((Step3F)(void *)c->step)(c->inst, t, h, 1, &ev, &term, &early, &last);
        return (!FAILED(st) && term) ? 3 : st; /* the FMU asked to terminate: the run cannot go on (as in Python) */
    }
    return c->step(c->inst, t, h, 1);
}

enum { OP_SET = 1, OP_PUSH = 2, OP_PULL = 3, OP_STEP = 4, OP_SYNC = 5, OP_XCHG = 6 };

typedef struct {
    int code, comp;
    int guard, rate; /* guard 0 always, 1 k % rate == 0, 2 (k+1) % rate == 0 || k+1 == n */
    int dst, src;    /* OP_SET: V[dst] = V[src] */
} Op;

typedef struct {
    double t0, h;
    long n;
    int n_comp, n_ops_a, n_ops_bc;
    const Comp *comps;
    const Op *ops_a, *ops_bc;
    double *V;
    int n_ext;
    const int *ext_slot;   /* V slot of external input j */
    const double *ext;     /* samples of steps ext_k0 .. (one row of n_ext per step), row major */
    int n_rec;
    const int *rec_slot;
    double *rec;           /* rows of steps rec_k0 .. (n_rec values each), row major */
    int n_guard;           /* NaN/Inf guard over V[guard_first .. guard_first + n_guard) */
    int guard_first;
    int n_bounds;
    const int *bound_slot;
    const double *bound_lo, *bound_hi;
    long ext_k0, rec_k0;   /* the steps whose samples/rows ext and rec start with (the caller streams chunks) */
} Plan;

typedef struct {
    long k;        /* step at which it failed */
    int kind;      /* 1 component status, 2 non-finite, 3 bound */
    int comp, op, status, index;
    long rows;     /* steps 0 .. rows-1 are recorded after the last call (rec holds those from rec_k0 on) */
} Fail;

static int guard_ok(const Op *o, long k, long n) {
    if (o->guard == 0) return 1;
    if (o->guard == 1) return k % o->rate == 0;
    return (k + 1) % o->rate == 0 || k + 1 == n;
}

static int run_ops(const Plan *p, const Op *ops, int n_ops, long k, Fail *f) {
    double *V = p->V;
    double t = p->t0 + k * p->h;
    for (int i = 0; i < n_ops; i++) {
        const Op *o = &ops[i];
        if (!guard_ok(o, k, p->n)) continue;
        const Comp *c = &p->comps[o->comp];
        int st = 0;
        switch (o->code) {
        case OP_SET:
            V[o->dst] = V[o->src];
            break;
        case OP_PUSH:
            st = comp_set(c, V + c->in_slot);
            break;
        case OP_PULL:
            st = comp_get(c, V + c->out_slot);
            break;
        case OP_STEP: {
            double hh = p->h * (k + c->rate <= p->n ? c->rate : p->n - k);
            st = comp_step(c, t, hh);
            break;
        }
        case OP_XCHG: /* set inputs, get (feedthrough) outputs */
            st = comp_set(c, V + c->in_slot);
            if (FAILED(st)) { f->op = OP_PUSH; goto failed; }
            st = comp_get(c, V + c->out_slot);
            if (FAILED(st)) { f->op = OP_PULL; goto failed; }
            continue;
        case OP_SYNC: /* set inputs, step, get outputs (a component nobody reads between them) */
            st = comp_set(c, V + c->in_slot);
            if (!FAILED(st)) {
                st = comp_step(c, t, p->h);
                if (!FAILED(st)) {
                    st = comp_get(c, V + c->out_slot);
                    if (FAILED(st)) { f->op = OP_PULL; goto failed; }
                } else { f->op = OP_STEP; goto failed; }
            } else { f->op = OP_PUSH; goto failed; }
            continue;
        }
        if (FAILED(st)) {
            f->op = o->code;
            goto failed;
        }
        continue;
    failed:
        f->k = k; f->kind = 1; f->comp = o->comp; f->status = st;
        return 0;
    }
    return 1;
}

/* The Python path's one-call-per-step for an FMU: set inputs, doStep, get outputs. Returns 0 (or 1, Warning) on
 * success, else CODE(which, status) (which: 1 set, 2 doStep, 3 get). FMI 2.0 and FMI 3.0 signatures. */
typedef struct {
    Comp c;
    const double *in;
    double *out;
} Sync;

int lsffc_sync2(const Sync *s, double t, double h) {
    const Comp *c = &s->c;
    int st = c->n_in ? c->set(c->inst, c->vr_in, (size_t)c->n_in, s->in) : 0;
    if (FAILED(st)) return CODE(1, st);
    st = c->step(c->inst, t, h, 1);
    if (FAILED(st)) return CODE(2, st);
    st = c->n_out ? c->get(c->inst, c->vr_out, (size_t)c->n_out, s->out) : 0;
    if (FAILED(st)) return CODE(3, st);
    return 0;
}

/* set inputs then get outputs in one call (a feedthrough component at t_k); codes as lsffc_sync2 (which 1, 3). */
int lsffc_xchg2(const Sync *s) {
    const Comp *c = &s->c;
    int st = c->n_in ? c->set(c->inst, c->vr_in, (size_t)c->n_in, s->in) : 0;
    if (FAILED(st)) return CODE(1, st);
    st = c->n_out ? c->get(c->inst, c->vr_out, (size_t)c->n_out, s->out) : 0;
    if (FAILED(st)) return CODE(3, st);
    return 0;
}

int lsffc_xchg3(const Sync *s) {
    const Comp *c = &s->c;
    int st = c->n_in ? ((Set3F)(void *)c->set)(c->inst, c->vr_in, (size_t)c->n_in, s->in, (size_t)c->n_in) : 0;
    if (FAILED(st)) return CODE(1, st);
    st = c->n_out ? ((Get3F)(void *)c->get)(c->inst, c->vr_out, (size_t)c->n_out, s->out, (size_t)c->n_out) : 0;
    if (FAILED(st)) return CODE(3, st);
    return 0;
}

int lsffc_sync3(const Sync *s, double t, double h) {
    const Comp *c = &s->c;
    _Bool ev = 0, term = 0, early = 0;
    double last = 0.0;
    int st = c->n_in ? ((Set3F)(void *)c->set)(c->inst, c->vr_in, (size_t)c->n_in, s->in, (size_t)c->n_in) : 0;
    if (FAILED(st)) return CODE(1, st);
    st = ((Step3F)(void *)c->step)(c->inst, t, h, 1, &ev, &term, &early, &last);
    if (FAILED(st)) return CODE(2, st);
    if (term) return CODE(2, 3);
    st = c->n_out ? ((Get3F)(void *)c->get)(c->inst, c->vr_out, (size_t)c->n_out, s->out, (size_t)c->n_out) : 0;
    if (FAILED(st)) return CODE(3, st);
    return 0;
}

static void load_ext(const Plan *p, long k) {
    for (int j = 0; j < p->n_ext; j++) p->V[p->ext_slot[j]] = p->ext[(k - p->ext_k0) * p->n_ext + j];
}

static void record(const Plan *p, long k) {
    double *r = p->rec + (k - p->rec_k0) * p->n_rec;
    for (int j = 0; j < p->n_rec; j++) r[j] = p->V[p->rec_slot[j]];
}

static long run_chunk(const Plan *p, long k0, long k1, int final, Fail *f) {
    f->kind = 0;
    for (long k = k0; k < k1; k++) {
        load_ext(p, k);
        if (!run_ops(p, p->ops_a, p->n_ops_a, k, f)) return k - k0;
        record(p, k);
        if (!run_ops(p, p->ops_bc, p->n_ops_bc, k, f)) return k - k0 + 1;
        double s = 0.0;
        for (int j = 0; j < p->n_guard; j++) s += p->V[p->guard_first + j];
        if (!isfinite(s)) {
            f->k = k + 1; f->kind = 2;
            return k - k0 + 1;
        }
        for (int j = 0; j < p->n_bounds; j++) {
            double v = p->V[p->bound_slot[j]];
            if (!(v >= p->bound_lo[j] && v <= p->bound_hi[j])) {
                f->k = k + 1; f->kind = 3; f->index = j;
                return k - k0 + 1;
            }
        }
    }
    if (final) {
        load_ext(p, p->n);
        if (!run_ops(p, p->ops_a, p->n_ops_a, p->n, f)) return k1 - k0;
        record(p, p->n);
        return k1 - k0 + 1;
    }
    return k1 - k0;
}

/* Steps k0 .. k1-1 (and, with final != 0, the last communication point n). Returns the number of rows recorded
 * after k0 (k1 - k0 (+1) on success); on failure f->kind != 0 and rows up to the failing step are recorded.
 * f->rows: the rows recorded so far in all, so a caller interrupted right after the call still finds them. */
long lsffc_fastpath_run(const Plan *p, long k0, long k1, int final, Fail *f) {
    long got = run_chunk(p, k0, k1, final, f);
    f->rows = k0 + got;
    return got;
}
