/* cdyn compiled backend: scipy's DOP853 as an explicit method of the shared step loop
 * (uk_explicit.c): its error norm, its dense output of order 7 (three extra stages,
 * evaluated only for a step with a sample inside) and the exported driver cdyn_dop853.
 * The tableau is dop853_tables.c's; the numbers are scipy/integrate/_ivp/rk.py's.
 */

/* scipy's DOP853 error norm: |h| e5 / sqrt((e5 + 0.01 e3) ny) from the two embedded
 * estimates, each scaled by atol_i + max(|y|, |y_new|) rtol. */
static double dop853_error_norm(const explicit_step_t *s, double h)
{
    const int ny = s->ny;
    const double rtol = s->run->rtol;
    double e5 = 0.0, e3 = 0.0;
    for (int i = 0; i < ny; i++) {
        double sc = CDYN_ATOL(s->run, i) + fmax(fabs(s->y[i]), fabs(s->y_new[i])) * rtol;
        double a5 = 0.0, a3 = 0.0;
        for (int j = 0; j <= N_STAGES; j++) {
            a5 += s->K[j * ny + i] * cdyn_E5[j];
            a3 += s->K[j * ny + i] * cdyn_E3[j];
        }
        a5 /= sc; a3 /= sc;
        e5 += a5 * a5; e3 += a3 * a3;
    }
    if (e5 == 0.0 && e3 == 0.0) return 0.0;
    return fabs(h) * e5 / sqrt((e5 + 0.01 * e3) * ny);
}

/* The extra stages and the interpolant's coefficients F (INTERPOLATOR_POWER rows) in D. */
static int dop853_dense(explicit_step_t *s)
{
    const int ny = s->ny;
    const double h = s->h;
    double *K = s->K, *F = s->D;
    int st = rk_stages(s, N_STAGES + 1, N_STAGES_EXTENDED, s->t, h);
    if (st) return st;
    for (int i = 0; i < ny; i++) {
        double dlt = s->y_new[i] - s->y[i], f_old = K[i];
        F[0 * ny + i] = dlt;
        F[1 * ny + i] = h * f_old - dlt;
        F[2 * ny + i] = 2 * dlt - h * (s->f_new[i] + f_old);
        for (int k = 0; k < INTERPOLATOR_POWER - 3; k++) {
            double acc = 0.0;
            for (int j = 0; j < N_STAGES_EXTENDED; j++) acc += cdyn_D[k][j] * K[j * ny + i];
            F[(3 + k) * ny + i] = h * acc;
        }
    }
    return 0;
}

/* scipy's Dop853DenseOutput at ts: y + F evaluated in Horner form in x and 1 - x. */
static void dop853_interpolate(const explicit_step_t *s, double ts, double *ys)
{
    const int ny = s->ny;
    const double *F = s->D;
    double x = (ts - s->t) / (s->t_new - s->t);
    for (int i = 0; i < ny; i++) {
        double v = 0.0;
        for (int k = INTERPOLATOR_POWER - 1, idx = 0; k >= 0; k--, idx++) {
            v += F[k * ny + i];
            v *= (idx % 2 == 0) ? x : 1.0 - x;
        }
        ys[i] = v + s->y[i];
    }
}

static const explicit_method_t dop853_method = {
    .stages = N_STAGES, .k_rows = N_STAGES_EXTENDED, .dense_rows = INTERPOLATOR_POWER,
    .error_order = 7, .error_exponent = ERROR_EXPONENT,
    .A = &cdyn_A[0][0], .a_stride = N_STAGES_EXTENDED, .B = cdyn_B, .C = cdyn_C,
    .error_norm = dop853_error_norm, .dense = dop853_dense,
    .interpolate = dop853_interpolate,
};

/* DOP853 from run->t to run->t1 (explicit_run: chunks, samples, step log, statuses). */
int cdyn_dop853(const cdyn_model_t *md, cdyn_run_t *run, const cdyn_explicit_args_t *args)
{
    return explicit_run(md, run, args, &dop853_method);
}
