/*
 * The parts of fmu-moda's FMI runtimes that know the model but not the FMI
 * version: the Jacobian's row and column lookup and the co-simulation
 * integrator, an embedded Dormand-Prince 5(4) method with error control. It
 * is written here because an FMU must be self-contained C; no solver
 * library is bundled.
 */

#ifndef FMU_MODA_MODEL_RUNTIME_H
#define FMU_MODA_MODEL_RUNTIME_H

#include <math.h>
#include <stddef.h>

#include "model.h"

#define ARRAY_SIZE(n) ((n) > 0 ? (n) : 1)

enum { KIND_PARAMETER, KIND_CALCULATED, KIND_STATE, KIND_DERIVATIVE, KIND_INPUT, KIND_OUTPUT, KIND_LOCAL };

#define N_ROWS (N_STATES + N_OUTPUTS)
#define N_COLUMNS (N_STATES + N_INPUTS)

static int all_finite(const double *values, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) if (!isfinite(values[i])) return 0;
    return 1;
}

/* Row of the Jacobian for a derivative or output, -1 for anything else. */
static int row_of(unsigned int vr) {
    int i;
    for (i = 0; i < N_STATES; i++) if (DERIVATIVE_VR[i] == vr) return i;
    for (i = 0; i < N_OUTPUTS; i++) if (OUTPUT_VR[i] == vr) return N_STATES + i;
    return -1;
}

/* Column of the Jacobian for a state or input, -1 for anything else. */
static int column_of(unsigned int vr) {
    int i;
    for (i = 0; i < N_STATES; i++) if (STATE_VR[i] == vr) return i;
    for (i = 0; i < N_INPUTS; i++) if (INPUT_VR[i] == vr) return N_STATES + i;
    return -1;
}

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_EVENT, MODE_CONTINUOUS, MODE_STEP, MODE_TERMINATED, MODE_ERROR } Mode;

/* Everything an FMU state (get/set/serialise) must restore. */
typedef struct {
    double r[ARRAY_SIZE(N_REALS)];
    double time;
    Mode mode;
    int dirty;               /* r's derivatives and outputs are stale */
    double last_step_size;   /* CS: last accepted internal step, the next one's first guess */
} Snapshot;

/* The state right after instantiation (and after reset). */
static void snapshot_start(Snapshot *now) {
    int i;
    for (i = 0; i < N_REALS; i++) now->r[i] = START[i];
    calculate_parameters(now->r);
    now->time = 0;
    now->mode = MODE_INSTANTIATED;
    now->dirty = 1;
    now->last_step_size = 0;
}

/* Bring derivatives, outputs and locals up to date with states and inputs. */
static void snapshot_refresh(Snapshot *now) {
    if (now->dirty) {
        evaluate(now->r, now->time);
        now->dirty = 0;
    }
}

/* Why r[index] cannot be set in the current mode, or NULL if it can. */
static const char *not_settable(unsigned int index, Mode mode) {
    int kind = KIND[index];
    if (kind == KIND_PARAMETER)
        return (mode == MODE_CONTINUOUS || mode == MODE_TERMINATED || mode == MODE_ERROR)
                   ? "parameter %s cannot be set in this mode" : NULL;
    if (kind == KIND_STATE)
        return (mode != MODE_INSTANTIATED && mode != MODE_INITIALIZATION)
                   ? "state %s can only be set before initialization ends; set continuous states instead" : NULL;
    return kind == KIND_INPUT ? NULL : "variable %s is not settable";
}

static void set_states(Snapshot *now, const double *x) {
    int i;
    for (i = 0; i < N_STATES; i++) now->r[STATE_VR[i]] = x[i];
    now->dirty = 1;
}

static void get_states(const Snapshot *now, double *x) {
    int i;
    for (i = 0; i < N_STATES; i++) x[i] = now->r[STATE_VR[i]];
}

/* Derivatives at the current point; 0 if one is not finite. */
static int get_derivatives(Snapshot *now, double *dx) {
    int i;
    snapshot_refresh(now);
    for (i = 0; i < N_STATES; i++) dx[i] = now->r[DERIVATIVE_VR[i]];
    return all_finite(dx, N_STATES);
}

/* Derivatives at (t, x) with inputs and parameters as they are in r. */
static void derivatives_at(double *r, double t, const double *x, double *dx) {
    int i;
    for (i = 0; i < N_STATES; i++) r[STATE_VR[i]] = x[i];
    evaluate(r, t);
    for (i = 0; i < N_STATES; i++) dx[i] = r[DERIVATIVE_VR[i]];
}

/* Dormand-Prince 5(4) over [t0, t0 + h_total], adaptive, first-same-as-last;
   the states in r advance, inputs and parameters stay. Returns 0 on failure. */
static int integrate(double *r, double t0, double h_total, double rtol, double *last_step_size) {
    static const double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
    static const double a21 = 1.0 / 5;
    static const double a31 = 3.0 / 40, a32 = 9.0 / 40;
    static const double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
    static const double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
    static const double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176, a65 = -5103.0 / 18656;
    static const double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784, b6 = 11.0 / 84;
    static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200, e6 = 22.0 / 525, e7 = -1.0 / 40;
    double x[ARRAY_SIZE(N_STATES)], y[ARRAY_SIZE(N_STATES)], xnew[ARRAY_SIZE(N_STATES)];
    double k1[ARRAY_SIZE(N_STATES)], k2[ARRAY_SIZE(N_STATES)], k3[ARRAY_SIZE(N_STATES)], k4[ARRAY_SIZE(N_STATES)];
    double k5[ARRAY_SIZE(N_STATES)], k6[ARRAY_SIZE(N_STATES)], k7[ARRAY_SIZE(N_STATES)];
    double t = t0, t_end = t0 + h_total, h;
    double atol = rtol * 1e-2;
    int i, steps = 0;
    if (N_STATES == 0) return 1;
    for (i = 0; i < N_STATES; i++) x[i] = r[STATE_VR[i]];
    h = *last_step_size > 0 ? *last_step_size : h_total;
    if (h > h_total) h = h_total;
    derivatives_at(r, t, x, k1);
    while (t < t_end - 1e-14 * fabs(t_end)) {
        double error = 0;
        if (t + h > t_end) h = t_end - t;
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + h * a21 * k1[i];
        derivatives_at(r, t + c2 * h, y, k2);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + h * (a31 * k1[i] + a32 * k2[i]);
        derivatives_at(r, t + c3 * h, y, k3);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + h * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i]);
        derivatives_at(r, t + c4 * h, y, k4);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + h * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]);
        derivatives_at(r, t + c5 * h, y, k5);
        for (i = 0; i < N_STATES; i++) y[i] = x[i] + h * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] + a65 * k5[i]);
        derivatives_at(r, t + h, y, k6);
        for (i = 0; i < N_STATES; i++) xnew[i] = x[i] + h * (b1 * k1[i] + b3 * k3[i] + b4 * k4[i] + b5 * k5[i] + b6 * k6[i]);
        derivatives_at(r, t + h, xnew, k7);
        for (i = 0; i < N_STATES; i++) {
            double estimate = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]);
            double scale = atol * STATE_NOMINAL[i] + rtol * fmax(fabs(x[i]), fabs(xnew[i]));
            error = fmax(error, fabs(estimate) / scale);
        }
        if (!isfinite(error)) return 0;
        if (error <= 1.0) {
            t += h;
            for (i = 0; i < N_STATES; i++) { x[i] = xnew[i]; k1[i] = k7[i]; }
            if (t < t_end) *last_step_size = h;
        }
        h *= fmin(5.0, fmax(0.2, 0.9 * pow(error > 1e-10 ? error : 1e-10, -0.2)));
        if (h < 1e-14 * fmax(1.0, fabs(t)) || ++steps > 10000000) return 0;
    }
    for (i = 0; i < N_STATES; i++) r[STATE_VR[i]] = x[i];
    return 1;
}

#endif
