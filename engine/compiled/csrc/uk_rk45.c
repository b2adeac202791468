/* cdyn compiled backend: scipy's RK45 (Dormand-Prince 5(4), included last).
 *
 * The method of scipy/integrate/_ivp/rk.py's RK45: the same tableau (C, A, B, the error
 * weights E and the dense-output matrix P of Shampine's quartic interpolant, written here
 * as the same quotients of integers, which C rounds as Python does), the error norm
 * rms(h K^T E / scale) with scale = atol + max(|y|, |y_new|) rtol, the step-size control
 * (safety 0.9, factors in [0.2, 10], exponent -1/5, no growth right after a rejection) and
 * select_initial_step at error-estimator order 4. The step loop is cdyn_dop853's
 * (explicit_run, uk_explicit.c): the same arguments, chunks, sample window, projection of
 * step ends and samples (CDYN_FORMULATION_PROJECTION), constraint-velocity hand-backs,
 * status codes and stepping timer (run->step_s). The state is cdyn_dop853's too: with the
 * model's nw = 1 its last entry is the work
 * W / sigma, which rhs() advances, the error norm weighs like any other entry (sigma puts
 * it on the energy's scale), project_state() and the constraint-velocity partition leave
 * alone and every sample row carries (the caller carries it across restarts).
 */

#define RK45_STAGES 6
#define RK45_ERROR_EXPONENT (-1.0 / 5.0)
#define RK45_P_COLUMNS 4

static const double rk45_C[RK45_STAGES] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0};
static const double rk45_A[RK45_STAGES][RK45_STAGES - 1] = {
    {0, 0, 0, 0, 0},
    {1.0 / 5, 0, 0, 0, 0},
    {3.0 / 40, 9.0 / 40, 0, 0, 0},
    {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656}};
static const double rk45_B[RK45_STAGES] = {35.0 / 384, 0, 500.0 / 1113, 125.0 / 192,
                                           -2187.0 / 6784, 11.0 / 84};
static const double rk45_E[RK45_STAGES + 1] = {-71.0 / 57600, 0, 71.0 / 16695, -71.0 / 1920,
                                               17253.0 / 339200, -22.0 / 525, 1.0 / 40};
static const double rk45_P[RK45_STAGES + 1][RK45_P_COLUMNS] = {
    {1, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432},
    {0, 0, 0, 0},
    {0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933,
     87487479700.0 / 32700410799},
    {0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072},
    {0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408,
     701980252875.0 / 199316789632},
    {0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844},
    {0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423}};

/* rms(h K^T E / scale), scale = atol + max(|y|, |y_new|) rtol. */
static double rk45_error_norm(const explicit_step_t *s, double h)
{
    const int ny = s->ny;
    const double rtol = s->run->rtol;
    double e2 = 0.0;
    for (int i = 0; i < ny; i++) {
        double sc = CDYN_ATOL(s->run, i) + fmax(fabs(s->y[i]), fabs(s->y_new[i])) * rtol, e = 0.0;
        for (int j = 0; j <= RK45_STAGES; j++) e += s->K[j * ny + i] * rk45_E[j];
        e = e * h / sc;
        e2 += e * e;
    }
    return sqrt(e2) / sqrt((double)ny);
}

/* The dense output's Q = K^T P (RK45_P_COLUMNS rows) in D. */
static int rk45_dense(explicit_step_t *s)
{
    const int ny = s->ny;
    for (int i = 0; i < ny; i++)
        for (int c = 0; c < RK45_P_COLUMNS; c++) {
            double acc = 0.0;
            for (int j = 0; j <= RK45_STAGES; j++) acc += s->K[j * ny + i] * rk45_P[j][c];
            s->D[c * ny + i] = acc;
        }
    return 0;
}

/* y_old + h Q [x, x^2, x^3, x^4] at ts, x = (ts - t) / h. */
static void rk45_interpolate(const explicit_step_t *s, double ts, double *ys)
{
    const int ny = s->ny;
    const double h = s->h;
    double x = (ts - s->t) / h, pw[RK45_P_COLUMNS];
    pw[0] = x;
    for (int c = 1; c < RK45_P_COLUMNS; c++) pw[c] = pw[c - 1] * x;
    for (int i = 0; i < ny; i++) {
        double v = 0.0;
        for (int c = 0; c < RK45_P_COLUMNS; c++) v += s->D[c * ny + i] * pw[c];
        ys[i] = h * v + s->y[i];
    }
}

static const explicit_method_t rk45_method = {
    .stages = RK45_STAGES, .k_rows = RK45_STAGES + 1, .dense_rows = RK45_P_COLUMNS,
    .error_order = 4, .error_exponent = RK45_ERROR_EXPONENT,
    .A = &rk45_A[0][0], .a_stride = RK45_STAGES - 1, .B = rk45_B, .C = rk45_C,
    .error_norm = rk45_error_norm, .dense = rk45_dense, .interpolate = rk45_interpolate,
};

/* RK45 from run->t to run->t1 (explicit_run: the loop and statuses of cdyn_dop853). */
int cdyn_rk45(const cdyn_model_t *md, cdyn_run_t *run, const cdyn_explicit_args_t *args)
{
    return explicit_run(md, run, args, &rk45_method);
}
