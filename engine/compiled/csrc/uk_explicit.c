/* cdyn compiled backend: the step loop of the explicit Runge-Kutta drivers (cdyn_dop853,
 * cdyn_rk45) and the pieces of an accepted step that every driver shares (Radau's too).
 *
 * Included by cdyn_drivers.c after uk_dop853.c (Eq. (5), rhs(), initial_step()) and
 * uk_events.c (sample_fn, the events of a step) and before the drivers. An explicit
 * method brings its tableau, its error norm and its dense output (explicit_method_t);
 * explicit_run() does the rest as scipy's rk.py does: the step-size control, the accepted step's bookkeeping (step log, finiteness, the rank
 * test, projection of the step's end, the events, samples from the dense output, the
 * constraint-velocity re-partition check) and the ending. Moving the loop here changed no
 * floating-point operation and no order of one: both drivers give the same numbers as
 * when each had its own copy.
 */

typedef struct explicit_method explicit_method_t;

/* The arrays of one call of an explicit driver. */
typedef struct {
    cdyn_ws_t *ws;
    cdyn_run_t *run;
    const explicit_method_t *method;
    const double *p;
    int ny;                 /* the state's size (run->ny for constraint-velocity) */
    double *y, *f;          /* the step's start and f there */
    double *K;              /* the stages, row s at K + s * ny (method->k_rows rows) */
    double *D;              /* the dense output's coefficients (method->dense_rows rows) */
    double *y_new, *f_new;  /* the attempt's end and f there */
    double *yt;             /* scratch: a stage's state */
    double *err_y;          /* the failing state */
    double t, t_new, h;     /* the accepted step: start, end, t_new - t (dense output) */
    int dense_ready;        /* D holds this step's coefficients */
} explicit_step_t;

/* What an explicit method brings to the shared loop. */
struct explicit_method {
    int stages;             /* stages of a step; row `stages` of K receives f_new */
    int k_rows;             /* rows of K (the dense output's extra stages too) */
    int dense_rows;         /* rows of D */
    int error_order;        /* order of the error estimate (initial_step) */
    double error_exponent;  /* of the step-size control: -1 / (error_order + 1) */
    const double *A;        /* the tableau: row s of A at A + s * a_stride, */
    int a_stride;
    const double *B, *C;    /* weights (stages), nodes (k_rows) */
    /* the attempt's error norm from K, y and y_new */
    double (*error_norm)(const explicit_step_t *s, double h);
    /* the dense-output coefficients into D (once per step that has a sample); status */
    int (*dense)(explicit_step_t *s);
    /* the dense output at ts strictly inside the step, into ys (ny) */
    void (*interpolate)(const explicit_step_t *s, double ts, double *ys);
};

/* Every driver's next attempt from t with step size *h_abs (as scipy): its end t_new
 * (clipped at t1), *h = t_new - t and *h_abs = |*h|. */
static double attempt_end(double t, double t1, double *h_abs, double *h)
{
    double t_new = t + *h_abs;
    if (t_new > t1) t_new = t1;
    *h = t_new - t;
    *h_abs = fabs(*h);
    return t_new;
}

/* Stages first..last-1: K[k] = f(t + C[k] h, y + h sum_{j<k} A[k][j] K[j]); status. */
static int rk_stages(explicit_step_t *s, int first, int last, double t, double h)
{
    const explicit_method_t *m = s->method;
    const int ny = s->ny;
    for (int k = first; k < last; k++) {
        const double *a = m->A + k * m->a_stride;
        for (int i = 0; i < ny; i++) {
            double dy = 0.0;
            for (int j = 0; j < k; j++) dy += s->K[j * ny + i] * a[j];
            s->yt[i] = s->y[i] + dy * h;
        }
        int st = rhs(s->ws, s->run, t + m->C[k] * h, s->yt, s->p, s->K + k * ny, s->err_y);
        if (st) return st;
    }
    return 0;
}

/* One attempt (scipy's rk_step): the stages, y_new = y + h K^T B, f_new = f(t + h, y_new)
 * into K's row `stages`; status. */
static int rk_step(explicit_step_t *s, double t, double h)
{
    const explicit_method_t *m = s->method;
    const int ny = s->ny;
    int st;
    memcpy(s->K, s->f, sizeof(double) * ny);
    if ((st = rk_stages(s, 1, m->stages, t, h))) return st;
    for (int i = 0; i < ny; i++) {
        double acc = 0.0;
        for (int j = 0; j < m->stages; j++) acc += s->K[j * ny + i] * m->B[j];
        s->y_new[i] = s->y[i] + h * acc;
    }
    if ((st = rhs(s->ws, s->run, t + h, s->y_new, s->p, s->f_new, s->err_y))) return st;
    memcpy(s->K + m->stages * ny, s->f_new, sizeof(double) * ny);
    return 0;
}

/* The step's first bookkeeping, every driver's: count it, log it (step_t/step_h at
 * run->n_logged), then ST_STATE_NONFINITE (y_new in err_y, t_new in err_t) when its end
 * y_new (ny) is not finite, else 0. */
static int step_accepted(cdyn_run_t *run, double t, double t_new, const double *y_new,
                         int ny, double *step_t, double *step_h, double *err_y)
{
    run->n_steps++;
    step_t[run->n_logged] = t_new;
    step_h[run->n_logged] = t_new - t;
    run->n_logged++;
    for (int i = 0; i < ny; i++) {
        if (!isfinite(y_new[i])) {
            run->err_t = t_new;
            memcpy(err_y, y_new, sizeof(double) * ny);
            return ST_STATE_NONFINITE;
        }
    }
    return 0;
}

/* The samples of an accepted step ending at t_new with y_end (ny): each sample time up to
 * t_new gets y_end or the interpolant, projected onto the manifold on a projection run
 * (as every step end is), then its full row [q, q_dot(, W)] (constraint-velocity: from its
 * state, interpolated into cv_buf). 0 or the failing status (err_t, err_y set). */
static int take_samples(cdyn_ws_t *ws, cdyn_run_t *run, const double *p,
                        const double *sample_t, double *samples, double *err_y, int ny,
                        double t_new, const double *y_end, double *cv_buf,
                        sample_fn interpolate, void *step)
{
    const int ny_full = CDYN_NY(ws->md);
    const int cv = run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY;
    const int projecting = run->formulation == CDYN_FORMULATION_PROJECTION;
    int st;
    while (run->next_sample < run->n_samples && sample_t[run->next_sample] <= t_new) {
        double ts = sample_t[run->next_sample];
        double *out = samples + run->next_sample * ny_full;
        double *ys = cv ? cv_buf : out;
        if (ts == t_new) {
            memcpy(ys, y_end, sizeof(double) * ny);
        } else {
            if ((st = interpolate(step, ts, ys))) return st;
            if (projecting && (st = project_state(ws, run, ts, ys, p))) {
                run->err_t = ts;
                memcpy(err_y, ys, sizeof(double) * ny);
                return st;
            }
        }
        if (cv && (st = cv_full_state(ws, run, ts, ys, p, out))) {
            run->err_t = ts;
            return st;
        }
        run->next_sample++;
    }
    return 0;
}

/* Constraint-velocity after an accepted step to t < t1: 0 while its dependent set serves;
 * ST_RESTART (the caller re-chooses it from [q, q_dot] in err_y, the run goes on with
 * h_abs = min(h_last, t1 - t), f to be evaluated anew) when it degraded;
 * ST_DEP_NONFINITE when its dependent velocities are not finite. */
static int cv_repartition(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                          const double *p, double *err_y, double h_last)
{
    int restart = cv_needs_restart(ws, run, t, y, p, err_y);
    if (restart < 0) { run->err_t = t; return ST_DEP_NONFINITE; }
    if (!restart) return 0;
    run->h_abs = fmin(h_last, run->t1 - t);   /* as the Python driver: the last step size */
    run->have_f = 0;
    return ST_RESTART;
}

/* Every driver's ending: the stepping time of this call, the time reached, and the last
 * dependent velocities of a constraint-velocity run back to the caller (ws may be NULL
 * after a failed allocation). */
static void driver_end(cdyn_run_t *run, cdyn_ws_t *ws, double t, double clock_started,
                       double *cv_qd_dep)
{
    run->step_s += cdyn_clock() - clock_started;
    ws_flush_counts(ws, run);
    run->t = t;
    if (ws && run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY)
        memcpy(cv_qd_dep, ws->qd_dep, sizeof(double) * ws->n_dep);
}

/* sample_fn of the explicit drivers: the method's coefficients once per step, then its
 * interpolant. */
static int explicit_sample(void *step, double ts, double *ys)
{
    explicit_step_t *s = step;
    int st;
    if (!s->dense_ready) {
        if ((st = s->method->dense(s))) return st;
        s->dense_ready = 1;
    }
    s->method->interpolate(s, ts, ys);
    return 0;
}

/* The explicit method m from run->t to run->t1 (scipy's algorithm), sampling at
 * a->sample_t from the dense output. Stops with ST_PAUSE when run->n_steps reaches
 * run->chunk_end or run->max_steps (or the stream window is half full). a->y and a->f hold
 * the current state and its derivative; accepted steps are logged to a->step_t/step_h
 * (index run->n_logged, at most chunk_end - n_steps on entry). */
static int explicit_run(const cdyn_model_t *md, cdyn_run_t *run, const cdyn_explicit_args_t *a,
                        const explicit_method_t *m)
{
    const int ny_full = CDYN_NY(md);
    const int cv = run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY;
    cdyn_ws_t *ws = ws_new(md);
    const int ny = cv ? run->ny : ny_full;
    const int cv_no_memory = ws && cv && cv_load(ws, a->cv_index, a->cv_qd_dep);
    double *K = malloc(sizeof(double) * m->k_rows * ny_full);
    double *tmp = malloc(sizeof(double) * 5 * ny_full);
    double *D = malloc(sizeof(double) * m->dense_rows * ny_full);
    if (!ws || cv_no_memory || !K || !tmp || !D) { ws_free(ws); free(K); free(tmp); free(D); return ST_NO_MEMORY; }
    int st = 0;
    /* the spec's events (NULL without: none of their code runs) */
    events_t *ev = events_new(ws, run, a, ny, &st);
    if (st) { ws_free(ws); free(K); free(tmp); free(D); return st; }
    double *y = a->y, *f = a->f, *err_y = a->err_y;
    const double *p = a->p;
    explicit_step_t s = {.ws = ws, .run = run, .method = m, .p = p, .ny = ny, .y = y, .f = f,
                         .K = K, .D = D, .y_new = tmp, .f_new = tmp + ny, .yt = tmp + 2 * ny,
                         .err_y = err_y};
    double *y_new = s.y_new, *f_new = s.f_new, *scale = tmp + 3 * ny;
    /* projection: the projected end of the step (y_new stays the unprojected one, which the
     * dense output of this step interpolates to) */
    const int projecting = run->formulation == CDYN_FORMULATION_PROJECTION;
    double *y_end = projecting ? tmp + 4 * ny : y_new;
    double t = run->t;
    const double t1 = run->t1;
    const double clock_started = cdyn_clock();
    cdyn_timer_t timer = timer_start(clock_started);

    if (!run->have_f) {
        if ((st = rhs(ws, run, t, y, p, f, err_y))) goto out;
        run->have_f = 1;
    }
    if (run->h_abs <= 0.0 &&
            (st = initial_step(ws, run, ny, t, y, f, p, m->error_order, f_new, s.yt, scale,
                               err_y)))
        goto out;
    events_start(ev, t, y);

    while (t < t1) {
        if (run->n_steps >= run->chunk_end || run->n_steps >= run->max_steps ||
            CDYN_WINDOW_HALF_FULL(run) || events_buffer_low(ev) ||
            timer_expired(run, &timer)) {
            st = ST_PAUSE;
            goto out;
        }
        double min_step = 10.0 * fabs(nextafter(t, INFINITY) - t);
        double h_abs = run->h_abs < min_step ? min_step : run->h_abs;
        double h = 0.0, t_new = t;
        int accepted = 0, rejected = 0;
        while (!accepted) {
            if (h_abs < min_step) { st = ST_TOO_SMALL; goto out; }
            t_new = attempt_end(t, t1, &h_abs, &h);
            if ((st = rk_step(&s, t, h))) goto out;
            double err = m->error_norm(&s, h);
            if (err < 1.0) {
                double factor = (err == 0.0)
                    ? MAX_FACTOR : fmin(MAX_FACTOR, SAFETY * pow(err, m->error_exponent));
                if (rejected) factor = fmin(1.0, factor);
                h_abs *= factor;
                accepted = 1;
            } else {
                h_abs *= fmax(MIN_FACTOR, SAFETY * pow(err, m->error_exponent));
                rejected = 1;
            }
        }
        if ((st = step_accepted(run, t, t_new, y_new, ny, a->step_t, a->step_h, err_y)))
            goto out;
        if ((st = rank_accepted(ws, run, t_new, y_new, p, err_y))) goto out;
        if (projecting) {
            memcpy(y_end, y_new, sizeof(double) * ny);
            if ((st = project_state(ws, run, t_new, y_end, p))) {
                run->err_t = t_new;
                memcpy(err_y, y_new, sizeof(double) * ny);
                goto out;
            }
        }
        /* samples from the dense output (its coefficients only when a sample falls inside
         * the step); constraint-velocity interpolates its state into scale, free here */
        s.t = t;
        s.t_new = t_new;
        s.h = h;
        s.dense_ready = 0;
        if (ev) {  /* on the unprojected end y_new, which the dense output reaches */
            double t_stop = t_new;
            st = events_step(ev, t, t_new, y_new, explicit_sample, &s, &t_stop);
            if (st == ST_EVENT_STOP) {  /* the run ends at the event: samples up to it */
                int sst = take_samples(ws, run, p, a->sample_t, a->samples, err_y, ny,
                                       t_stop, ev->y_stop, scale, explicit_sample, &s);
                if (sst) { st = sst; goto out; }
                t = t_stop;
                memcpy(y, ev->y_stop, sizeof(double) * ny);
                run->t = t;
                goto out;
            }
            if (st) goto out;
        }
        if ((st = take_samples(ws, run, p, a->sample_t, a->samples, err_y, ny, t_new, y_end,
                               scale, explicit_sample, &s)))
            goto out;
        double h_last = t_new - t;
        t = t_new;
        memcpy(y, y_end, sizeof(double) * ny);
        if (projecting) {  /* FSAL: the next step starts from f at the projected state */
            if ((st = rhs(ws, run, t, y, p, f_new, err_y))) goto out;
        }
        memcpy(f, f_new, sizeof(double) * ny);
        run->h_abs = h_abs;
        run->t = t;
        if (cv && t < t1 && (st = cv_repartition(ws, run, t, y, p, err_y, h_last))) goto out;
    }
    st = ST_DONE;
out:
    driver_end(run, ws, t, clock_started, a->cv_qd_dep);
    events_free(ev);
    ws_free(ws); free(K); free(tmp); free(D);
    return st;
}
