/* cdyn compiled backend: scipy's RK45 (Dormand-Prince 5(4), included last).
 *
 * The method of scipy/integrate/_ivp/rk.py's RK45: the same tableau (C, A, B, the error
 * weights E and the dense-output matrix P of Shampine's quartic interpolant, written here
 * as the same quotients of integers, which C rounds as Python does), the error norm
 * rms(h K^T E / scale) with scale = atol + max(|y|, |y_new|) rtol, the step-size control
 * (safety 0.9, factors in [0.2, 10], exponent -1/5, no growth right after a rejection) and
 * select_initial_step at error-estimator order 4. The driver is cdyn_dop853's: the same
 * arguments, chunks, sample window, projection of step ends and samples (formulation 3),
 * constraint-velocity hand-backs (formulation 2), status codes and stepping timer
 * (run->step_s). The state is cdyn_dop853's too: with the model's nw = 1 its last entry is the work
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

/* RK45 from run->t to run->t1; the arguments and statuses of cdyn_dop853. */
int cdyn_rk45(const cdyn_model_t *md, cdyn_run_t *run, const double *p, double *y,
              double *f, const double *sample_t, double *samples, double *step_t,
              double *step_h, double *err_y, const int *cv_index, double *cv_qd_dep)
{
    const int ny_full = CDYN_NY(md);
    cdyn_ws_t *ws = ws_new(md);
    const int ny = run->formulation == 2 ? run->ny : ny_full;
    if (ws && run->formulation == 2) cv_load(ws, cv_index, cv_qd_dep);
    double *K = malloc(sizeof(double) * (RK45_STAGES + 1) * ny_full);
    double *tmp = malloc(sizeof(double) * 5 * ny_full);
    double *Qd = malloc(sizeof(double) * RK45_P_COLUMNS * ny_full);
    if (!ws || !K || !tmp || !Qd) { free(ws); free(K); free(tmp); free(Qd); return ST_NO_MEMORY; }
    double *y_new = tmp, *f_new = tmp + ny, *yt = tmp + 2 * ny, *scale = tmp + 3 * ny;
    const int projecting = run->formulation == FORMULATION_PROJECTION;
    double *y_end = projecting ? tmp + 4 * ny : y_new;  /* the projected end of a step */
    int st = 0;
    double t = run->t;
    const double t1 = run->t1, rtol = run->rtol, atol = run->atol;
    const double clock_started = cdyn_clock();

    if (!run->have_f) {
        if ((st = rhs(ws, run, t, y, p, f, err_y))) goto out;
        run->have_f = 1;
    }
    if (run->h_abs <= 0.0 &&
            (st = initial_step(ws, run, ny, t, y, f, p, 4, f_new, yt, scale, err_y)))
        goto out;

    while (t < t1) {
        if (run->n_steps >= run->chunk_end || run->n_steps >= run->max_steps ||
            CDYN_WINDOW_HALF_FULL(run)) { st = ST_PAUSE; goto out; }
        double min_step = 10.0 * fabs(nextafter(t, INFINITY) - t);
        double h_abs = run->h_abs < min_step ? min_step : run->h_abs;
        double h = 0.0, t_new = t;
        int accepted = 0, rejected = 0;
        while (!accepted) {
            if (h_abs < min_step) { st = ST_TOO_SMALL; goto out; }
            h = h_abs;
            t_new = t + h;
            if (t_new > t1) t_new = t1;
            h = t_new - t;
            h_abs = fabs(h);
            memcpy(K, f, sizeof(double) * ny);   /* rk_step */
            for (int s = 1; s < RK45_STAGES; s++) {
                for (int i = 0; i < ny; i++) {
                    double dy = 0.0;
                    for (int j = 0; j < s; j++) dy += K[j * ny + i] * rk45_A[s][j];
                    yt[i] = y[i] + dy * h;
                }
                if ((st = rhs(ws, run, t + rk45_C[s] * h, yt, p, K + s * ny, err_y))) goto out;
            }
            for (int i = 0; i < ny; i++) {
                double acc = 0.0;
                for (int j = 0; j < RK45_STAGES; j++) acc += K[j * ny + i] * rk45_B[j];
                y_new[i] = y[i] + h * acc;
            }
            if ((st = rhs(ws, run, t + h, y_new, p, f_new, err_y))) goto out;
            memcpy(K + RK45_STAGES * ny, f_new, sizeof(double) * ny);
            double e2 = 0.0;                     /* rms(h K^T E / scale) */
            for (int i = 0; i < ny; i++) {
                double sc = atol + fmax(fabs(y[i]), fabs(y_new[i])) * rtol, e = 0.0;
                for (int j = 0; j <= RK45_STAGES; j++) e += K[j * ny + i] * rk45_E[j];
                e = e * h / sc;
                e2 += e * e;
            }
            double err = sqrt(e2) / sqrt((double)ny);
            if (err < 1.0) {
                double factor = (err == 0.0) ? MAX_FACTOR
                                             : fmin(MAX_FACTOR, SAFETY * pow(err, RK45_ERROR_EXPONENT));
                if (rejected) factor = fmin(1.0, factor);
                h_abs *= factor;
                accepted = 1;
            } else {
                h_abs *= fmax(MIN_FACTOR, SAFETY * pow(err, RK45_ERROR_EXPONENT));
                rejected = 1;
            }
        }
        run->n_steps++;
        step_t[run->n_logged] = t_new;
        step_h[run->n_logged] = t_new - t;
        run->n_logged++;
        for (int i = 0; i < ny; i++) {
            if (!isfinite(y_new[i])) {
                run->err_t = t_new;
                memcpy(err_y, y_new, sizeof(double) * ny);
                st = ST_STATE_NONFINITE;
                goto out;
            }
        }
        if ((st = rank_accepted(ws, run, t_new, y_new, p, err_y))) goto out;
        if (projecting) {
            memcpy(y_end, y_new, sizeof(double) * ny);
            if ((st = project_state(ws, run, t_new, y_end, p))) {
                run->err_t = t_new;
                memcpy(err_y, y_new, sizeof(double) * ny);
                goto out;
            }
        }
        /* samples from the dense output y_old + h Q [x, x^2, x^3, x^4], Q = K^T P (built
         * only when a sample falls inside the step); projected as in cdyn_dop853 */
        int dense = 0;
        while (run->next_sample < run->n_samples && sample_t[run->next_sample] <= t_new) {
            double ts = sample_t[run->next_sample];
            double *out = samples + run->next_sample * ny_full;
            double *ys = run->formulation == 2 ? scale : out;
            if (ts == t_new) {
                memcpy(ys, y_end, sizeof(double) * ny);
            } else {
                if (!dense) {
                    for (int i = 0; i < ny; i++)
                        for (int c = 0; c < RK45_P_COLUMNS; c++) {
                            double acc = 0.0;
                            for (int j = 0; j <= RK45_STAGES; j++) acc += K[j * ny + i] * rk45_P[j][c];
                            Qd[c * ny + i] = acc;
                        }
                    dense = 1;
                }
                double x = (ts - t) / h, pw[RK45_P_COLUMNS];
                pw[0] = x;
                for (int c = 1; c < RK45_P_COLUMNS; c++) pw[c] = pw[c - 1] * x;
                for (int i = 0; i < ny; i++) {
                    double v = 0.0;
                    for (int c = 0; c < RK45_P_COLUMNS; c++) v += Qd[c * ny + i] * pw[c];
                    ys[i] = h * v + y[i];
                }
                if (projecting && (st = project_state(ws, run, ts, ys, p))) {
                    run->err_t = ts;
                    memcpy(err_y, ys, sizeof(double) * ny);
                    goto out;
                }
            }
            if (run->formulation == 2 && (st = cv_full_state(ws, run, ts, ys, p, out))) {
                run->err_t = ts;
                goto out;
            }
            run->next_sample++;
        }
        double h_last = t_new - t;
        t = t_new;
        memcpy(y, y_end, sizeof(double) * ny);
        if (projecting) {  /* FSAL: the next step starts from f at the projected state */
            if ((st = rhs(ws, run, t, y, p, f_new, err_y))) goto out;
        }
        memcpy(f, f_new, sizeof(double) * ny);
        run->h_abs = h_abs;
        run->t = t;
        if (run->formulation == 2 && t < t1) {
            int restart = cv_needs_restart(ws, run, t, y, p, err_y);
            if (restart < 0) { st = ST_DEP_NONFINITE; run->err_t = t; goto out; }
            if (restart) {         /* as the Python driver: restart with the last step size */
                run->h_abs = fmin(h_last, t1 - t);
                run->have_f = 0;
                st = ST_RESTART;
                goto out;
            }
        }
    }
    st = ST_DONE;
out:
    run->step_s += cdyn_clock() - clock_started;
    run->t = t;
    if (ws && run->formulation == 2) memcpy(cv_qd_dep, ws->qd_dep, sizeof(double) * ws->n_dep);
    free(ws); free(K); free(tmp); free(Qd);
    return st;
}
