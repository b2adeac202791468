/* cdyn compiled backend: the constraint-velocity formulation (the paper's Eq. 129, Fig. 2c).
 *
 * Included by cdyn_drivers.c after uk_dop853.c and uk_radau5.c. It mirrors
 * engine/formulations/constraint_velocity.py: the state is y = [q (n), q_dot_I (n - r)];
 * the r dependent velocities q_dot_D are solved from g = [phi_dot; psi](t, q, q_dot) = 0 at
 * every evaluation by Newton's method started from their last values (least squares in
 * J_D = dg/dq_dot_D: an LU when J_D is square, else the minimum-norm solution by Jacobi
 * SVD), and after each accepted step the set D is checked: when
 * sigma_min(J_D) < REPARTITION_RATIO * sigma_max(J) the integrator returns ST_RESTART and
 * the caller re-chooses D (QR with column pivoting, in Python: it happens a few times per
 * run) and restarts, exactly as the Python driver does.
 */

#define CV_NEWTON_MAX_ITER 20      /* VELOCITY_NEWTON_MAX_ITER of the Python formulation */
#define CV_TOL 1e-15               /* VELOCITY_TOL: relative residual / step accepted */
#define CV_REPARTITION_RATIO 0.1   /* REPARTITION_RATIO */

/* cv_index = [n_dep, dep_0 .. dep_{r-1}, ind_0 .. ind_{n-r-1}]; cv_qd_dep: the last q_dot_D.
 * Allocates this formulation's dense buffers (J, J_D and the SVD's G, V, zeroed: entries
 * velocity_jac never writes stay zero) at the first load; 0 or ST_NO_MEMORY. */
static int cv_load(cdyn_ws_t *ws, const int *cv_index, const double *cv_qd_dep)
{
    const size_t n = ws->md->n, m = ws->md->m;
    if (!ws_lazy(&ws->Jv, m * n) || !ws_lazy(&ws->JD, m * m) || ws_svd_buffers(ws))
        return ST_NO_MEMORY;
    ws->n_dep = cv_index[0];
    for (int k = 0; k < ws->n_dep; k++) {
        ws->dep[k] = cv_index[1 + k];
        ws->qd_dep[k] = cv_qd_dep[k];
    }
    for (int k = 0; k < ws->md->n - ws->n_dep; k++) ws->ind[k] = cv_index[1 + ws->n_dep + k];
    return 0;
}

/* g and J = dg/dq_dot at (t, q, qd) into ws->gv, ws->Jv; 0, or -1 if not finite. Entries
 * of J that are structurally zero are never written (cv_load allocates J zeroed). */
static int cv_constraints(cdyn_ws_t *ws, double t, const double *q, const double *qd,
                          const double *p)
{
    const cdyn_model_t *md = ws->md;
    int finite = 1;
    if (!ws->Jv) return -1;   /* never: a dependent set comes with cv_load's buffers */
    md->velocity_jac(t, q, qd, p, ws->gv, ws->Jv);
    for (int i = 0; i < md->m; i++) finite &= isfinite(ws->gv[i]);
    for (int i = 0; i < md->m * md->n; i++) finite &= isfinite(ws->Jv[i]);
    return finite ? 0 : -1;
}

/* step = least-squares solution of J_D step = g (J_D: m x r, columns dep of ws->Jv). */
static void cv_solve(cdyn_ws_t *ws, double *step)
{
    const int n = ws->md->n, m = ws->md->m, r = ws->n_dep;
    if (r == m) {
        for (int i = 0; i < m; i++)
            for (int k = 0; k < r; k++) ws->JD[i * r + k] = ws->Jv[i * n + ws->dep[k]];
        if (lu_real(m, ws->JD, ws->piv) == 0) {
            memcpy(step, ws->gv, sizeof(double) * m);
            lu_real_solve(m, ws->JD, ws->piv, step);
            return;
        }
    }
    /* minimum norm: pinv_solve takes G = J_D^T (r x m, column i at G[k * m + i]) */
    for (int k = 0; k < r; k++)
        for (int i = 0; i < m; i++) ws->G[k * m + i] = ws->Jv[i * n + ws->dep[k]];
    pinv_solve(r, m, ws->G, ws->V, ws->gv, step);
}

/* The full q_dot (ws->qv) from q and the independent velocities; 0 or ST_DEP_NONFINITE. */
static int cv_velocities(cdyn_ws_t *ws, double t, const double *q, const double *qd_ind,
                         const double *p)
{
    const int n = ws->md->n, m = ws->md->m, r = ws->n_dep;
    double *qd = ws->qv;
    for (int k = 0; k < n - r; k++) qd[ws->ind[k]] = qd_ind[k];
    for (int k = 0; k < r; k++) qd[ws->dep[k]] = ws->qd_dep[k];
    if (r == 0) return 0;
    double scale = 0.0;
    for (int i = 0; i < n; i++) scale = fmax(scale, fabs(qd[i]));
    scale += 1.0;
    for (int it = 0; it < CV_NEWTON_MAX_ITER; it++) {
        if (cv_constraints(ws, t, q, qd, p)) return ST_DEP_NONFINITE;
        double gmax = 0.0;
        for (int i = 0; i < m; i++) gmax = fmax(gmax, fabs(ws->gv[i]));
        if (gmax <= CV_TOL * scale) break;
        cv_solve(ws, ws->step);
        double smax = 0.0;
        for (int k = 0; k < r; k++) {
            qd[ws->dep[k]] -= ws->step[k];
            if (!isfinite(qd[ws->dep[k]])) return ST_DEP_NONFINITE;
            smax = fmax(smax, fabs(ws->step[k]));
        }
        if (smax <= CV_TOL * scale) break;
    }
    for (int k = 0; k < r; k++) ws->qd_dep[k] = qd[ws->dep[k]];
    return 0;
}

static int cv_rhs(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y, const double *p,
                  double *f, double *err_y)
{
    const int n = ws->md->n;
    run->nfev++;
    int st = cv_velocities(ws, t, y, y + n, p);
    if (!st) st = uk_acceleration(ws, run, t, y, ws->qv, p, ws->qdd);
    if (st) {             /* report the full state [q, q_dot] (as far as it is known) */
        run->err_t = t;
        memcpy(err_y, y, sizeof(double) * n);
        memcpy(err_y + n, ws->qv, sizeof(double) * n);
        return st;
    }
    memcpy(f, ws->qv, sizeof(double) * n);
    for (int k = 0; k < n - ws->n_dep; k++) f[n + k] = ws->qdd[ws->ind[k]];
    if (ws->md->nw) {
        /* the work W: the last entry of y = [q, q_dot_I, W] */
        f[run->ny - 1] = uk_work_rate(ws, t, y, ws->qv, p, ws->qdd) / run->work_scale;
        if (!isfinite(f[run->ny - 1])) {
            run->err_t = t;
            memcpy(err_y, y, sizeof(double) * n);
            memcpy(err_y + n, ws->qv, sizeof(double) * n);
            return ST_ACC_NONFINITE;
        }
    }
    return 0;
}

/* out = [q, q_dot] (2n), then W (2n + nw in all), represented by y at t. */
static int cv_full_state(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                         const double *p, double *out)
{
    const int n = ws->md->n;
    int st = cv_velocities(ws, t, y, y + n, p);
    if (st) return st;
    memcpy(out, y, sizeof(double) * n);
    memcpy(out + n, ws->qv, sizeof(double) * n);
    if (ws->md->nw) out[2 * n] = y[run->ny - 1];  /* W / sigma, as in the state */
    return 0;
}

/* Singular values of a (rows x cols, rows >= cols) matrix given column-wise in G
 * (column j at G[k * cols + j]) by one-sided Jacobi; smin, smax. G is overwritten. */
static void cv_singular_range(int rows, int cols, double *G, double *smin, double *smax)
{
    jacobi_orthogonalize(rows, cols, G, NULL);
    *smin = INFINITY;
    *smax = 0.0;
    for (int j = 0; j < cols; j++) {
        double s2 = 0.0;
        for (int k = 0; k < rows; k++) s2 += G[k * cols + j] * G[k * cols + j];
        *smin = fmin(*smin, sqrt(s2));
        *smax = fmax(*smax, sqrt(s2));
    }
}

/* The degradation threshold, CV_REPARTITION_RATIO unless the caller lowered it: when the
 * current set is still the one column pivoting would choose (J's velocity-quadratic rows
 * can make every set look degraded, Example 6D), Python keeps the set and lowers the
 * threshold below the present ratio, so C does not hand back at every step. */
static double cv_repartition_ratio = CV_REPARTITION_RATIO;

void cdyn_cv_set_ratio(double ratio) { cv_repartition_ratio = ratio; }

/* After an accepted step at (t, y): 1 when D must be re-chosen, 0 when not, -1 on failure.
 * out receives the full state [q, q_dot] at t (the caller restarts from it). */
static int cv_needs_restart(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                            const double *p, double *out)
{
    const int n = ws->md->n, m = ws->md->m, r = ws->n_dep;
    if (cv_full_state(ws, run, t, y, p, out)) return -1;
    if (r == 0) return 0;
    if (cv_constraints(ws, t, out, out + n, p)) return -1;
    double smin, smax, dummy;
    /* sigma(J_D), J_D: m x r (r <= m): columns of J_D */
    for (int k = 0; k < m; k++)
        for (int j = 0; j < r; j++) ws->G[k * r + j] = ws->Jv[k * n + ws->dep[j]];
    cv_singular_range(m, r, ws->G, &smin, &dummy);
    /* ||J||_2 = sigma_max(J^T), J^T: n x m (m <= n) */
    for (int k = 0; k < n; k++)
        for (int j = 0; j < m; j++) ws->G[k * m + j] = ws->Jv[j * n + k];
    cv_singular_range(n, m, ws->G, &dummy, &smax);
    return smin < cv_repartition_ratio * smax;
}
