/* C forms of native slaves for the compiled loop: each instance looks like an FMI 2.0 component to loop.c (set /
 * get by value reference, doStep), so the loop drives them exactly as it drives FMUs.
 *
 * Every kind repeats the arithmetic of its Python slave expression by expression, in the same order (compiled
 * with -ffp-contract=off: no fused multiply-add), so both give the same bits:
 *   quantizer      lsffc_cosim.control.converters.Converter     out = convert(in)
 *   sensors        lsffc_cosim.hybrid.physical.Sensors          noise (drawn in Python), A/D, force delay
 *   state_space    lsffc_cosim.hybrid.structure.StructureSlave  s+ = T [s; u] by the BLAS dgemv numpy uses
 *   pi_lead        lsffc_cosim.control.vrths_sample.PILeadController
 *   poly_extrap    lsffc_cosim.control.vrths_sample.PolyExtrapolation
 *   pi_correction  lsffc_cosim.control.feedback_correction.FeedbackCorrection
 * The layout of v (value references first, then parameters and state) is written by each slave's c_form().
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

enum { K_QUANTIZER = 1, K_SENSORS = 2, K_STATE_SPACE = 3, K_PI_LEAD = 4, K_POLY = 5, K_PI_CORR = 6 };

typedef void (*DgemvF)(int, int, int64_t, int64_t, double, const double *, int64_t, const double *, int64_t,
                       double, double *, int64_t);

typedef struct {
    int kind;
    int n;              /* state_space: states; poly_extrap: history length (order x node spacing) */
    int n_out;          /* state_space: outputs (x_t, then floors) */
    int dof;            /* state_space: index of the state that is x_t */
    double *v;          /* values by value reference, then parameters and state */
    const double *arr;  /* sensors: noise pairs (x, f); state_space: T, n x (n + 2) row major */
    long i;             /* sensors: index of the next noise pair */
    double *s, *o;      /* state_space: [state, u] vectors (current, next) */
    DgemvF dgemv;
} NativeOp;

static double convert(double x, double quantum, double limit) {
    if (limit > 0) x = x > limit ? limit : (x < -limit ? -limit : x);
    if (quantum > 0) x = quantum * floor(x / quantum + 0.5);
    return x;
}

/* sensors: v = x, force, x_t | x_m, f_e, x_t_q | quantum, limit, delay, nx, nf | buf[delay] */
static void sensors_out(double *v) {
    v[3] = convert(v[0] + v[9], v[6], v[7]);
    v[5] = convert(v[2], v[6], v[7]);
    v[4] = v[8] == 0 ? v[1] + v[10] : v[11];
}

/* pi_lead: v = x_t, x_m | u, y_p | c0, c1, d1 (lead), p0, p1, e1 (PI), quantum, limit | mem[4] | cur[4] */
static void pi_lead_out(double *v) {
    double *mem = v + 12, *cur = v + 16;
    double x_t = v[0];
    double y_lead = v[4] * x_t + v[5] * mem[0] - v[6] * mem[1];
    double y_p = convert(y_lead, v[10], v[11]);
    double e = convert(y_p - v[1], v[10], v[11]);
    double u = v[7] * e + v[8] * mem[2] - v[9] * mem[3];
    cur[0] = x_t; cur[1] = y_lead; cur[2] = e; cur[3] = u;
    v[3] = y_p;
    v[2] = u;
}

/* poly_extrap: v = x_t | u | w[n + 1] | hist[n] (newest first; n = order x node spacing) */
static void poly_out(const NativeOp *op) {
    double *v = op->v;
    const double *w = v + 2, *hist = v + 2 + op->n + 1;
    double u = w[0] * v[0];
    for (int i = 0; i < op->n; i++) u += w[i + 1] * hist[i];
    v[1] = u;
}

/* pi_correction: v = x_t, x_m, u_ff | u | c0, c1, d1 | e_prev, y_prev, e, y */
static void pi_corr_out(double *v) {
    double e = v[0] - v[1];
    double y = v[4] * e + v[5] * v[7] - v[6] * v[8];
    v[9] = e; v[10] = y;
    v[3] = v[2] + y;
}

static void refresh(NativeOp *op) {
    double *v = op->v;
    switch (op->kind) {
    case K_QUANTIZER: v[1] = convert(v[0], v[2], v[3]); break;
    case K_SENSORS: sensors_out(v); break;
    case K_PI_LEAD: pi_lead_out(v); break;
    case K_POLY: poly_out(op); break;
    case K_PI_CORR: pi_corr_out(v); break;
    default: break;  /* state_space: outputs change only when it steps */
    }
}

int lsffc_op_set(void *inst, const unsigned int *vr, size_t n, const double *value) {
    NativeOp *op = (NativeOp *)inst;
    for (size_t j = 0; j < n; j++) op->v[vr[j]] = value[j];
    refresh(op);
    return 0;
}

int lsffc_op_get(void *inst, const unsigned int *vr, size_t n, double *value) {
    NativeOp *op = (NativeOp *)inst;
    for (size_t j = 0; j < n; j++) value[j] = op->v[vr[j]];
    return 0;
}

int lsffc_op_step(void *inst, double t, double h, int no_prior) {
    NativeOp *op = (NativeOp *)inst;
    double *v = op->v;
    (void)t; (void)h; (void)no_prior;
    switch (op->kind) {
    case K_SENSORS: {
        int d = (int)v[8];
        if (d) {
            double *buf = v + 11;
            double f = v[1] + v[10];
            for (int j = 0; j < d - 1; j++) buf[j] = buf[j + 1];
            buf[d - 1] = f;
        }
        v[9] = op->arr[2 * op->i];
        v[10] = op->arr[2 * op->i + 1];
        op->i++;
        break;
    }
    case K_STATE_SPACE: {
        int n = op->n;
        op->s[n] = v[0];
        op->s[n + 1] = v[1];
        /* the call numpy makes for np.dot(T, s, out=o[:n]) with T C-contiguous: row major, no transpose */
        op->dgemv(101, 111, n, n + 2, 1.0, op->arr, n + 2, op->s, 1, 0.0, op->o, 1);
        double *tmp = op->s; op->s = op->o; op->o = tmp;
        v[2] = op->s[op->dof];
        if (!isfinite(op->s[0])) v[2] = NAN;  /* the Python slave stops here (diverged): the loop's guard will */
        for (int j = 1; j < op->n_out; j++) v[2 + j] = op->s[j - 1];
        return 0;
    }
    case K_PI_LEAD:
        for (int j = 0; j < 4; j++) v[12 + j] = v[16 + j];
        break;
    case K_POLY: {
        double *hist = v + 2 + op->n + 1;
        for (int j = op->n - 1; j > 0; j--) hist[j] = hist[j - 1];
        if (op->n > 0) hist[0] = v[0];
        break;
    }
    case K_PI_CORR:
        v[7] = v[9]; v[8] = v[10];
        break;
    default: break;
    }
    refresh(op);
    return 0;
}
