/* cdyn compiled backend: the release functions of the active unilateral rows.
 *
 * Included by cdyn_drivers.c after uk_dop853.c (Eq. (5), the workspace) and before
 * uk_events.c, which calls unilateral_release() after a model's event functions. Only a
 * library generated for one active set of unilateral rows (engine/compiled/
 * contact_codegen.py) has nrel > 0: there the active rows are holonomic rows of A (G,
 * with b = -rest), and the release function of each (engine/integrate/contact.py: the
 * contact force minus the gap acceleration, s = Lam - g_ddot) is the row's multiplier,
 * since the held row has g_ddot = 0 while it pushes (Lam > 0), and the two functions
 * share their zero where it stops pushing. The multipliers lam of Eq. (5) are those of
 * the constraint force: M q_ddot - Q = A^T lam, solved here in the least-squares sense
 * (the normal equations A A^T lam = A (M q_ddot - Q), A of full row rank at a contact).
 *
 * A dependent active set (the same floor twice, or a row implied by the others and the
 * holonomic rows) has no unique multipliers and A A^T is singular: there the rows that
 * depend on earlier ones are left out of the solve (their multiplier 0, the force carried
 * by the earlier rows of their dependency), and every active row of one dependency group
 * gets the group's summed multiplier (the Python driver's release function of a group:
 * the group stops holding where its force, shared in any way, turns to zero).
 * Every other library runs none of this code.
 */

/* A pivot of A A^T at most this fraction of its diagonal entry: the row depends on the
 * earlier rows (rounding leaves a dependent row's pivot at a few ulps of the diagonal). */
#define UNILATERAL_PIVOT_RTOL 1e-10
/* A dependency coefficient below this (relative to the largest) is zero. */
#define UNILATERAL_COEF_RTOL 1e-8

/* Scratch of the release functions of one driver call (unilateral_new; NULL when the
 * model has no release rows). */
typedef struct {
    double *qdd, *F;     /* n */
    double *N, *r;       /* m*m, m */
    double *c;           /* m: a dependent row's coefficients on the earlier rows */
    int *dep, *group;    /* m: row left out of the solve; its group (-1: none) */
} unilateral_t;

static void unilateral_free(unilateral_t *u)
{
    if (!u) return;
    free(u->qdd); free(u->F); free(u->N); free(u->r);
    free(u->c); free(u->dep); free(u->group);
    free(u);
}

/* The scratch for model md, or NULL (no release rows, or *status = ST_NO_MEMORY). */
static unilateral_t *unilateral_new(const cdyn_model_t *md, int *status)
{
    *status = 0;
    if (md->nrel <= 0) return NULL;
    unilateral_t *u = calloc(1, sizeof(unilateral_t));
    if (!u) { *status = ST_NO_MEMORY; return NULL; }
    const size_t n = md->n, m = md->m, d = sizeof(double);
    u->qdd = malloc(d * n); u->F = malloc(d * n);
    u->N = malloc(d * (m * m > 0 ? m * m : 1)); u->r = malloc(d * (m > 0 ? m : 1));
    const size_t mm = m > 0 ? m : 1;
    u->c = malloc(d * mm); u->dep = malloc(sizeof(int) * mm);
    u->group = malloc(sizeof(int) * mm);
    if (!u->qdd || !u->F || !u->N || !u->r || !u->c || !u->dep || !u->group) {
        unilateral_free(u);
        *status = ST_NO_MEMORY;
        return NULL;
    }
    return u;
}

/* The multipliers of a dependent set (N = A A^T in its lower part, r = A F; see the
 * top): the Cholesky factor with the dependent rows skipped, the basic solution into r
 * and each row's dependency group into u->group (the lowest row of the group). Returns 0,
 * or -1 where N cannot be factored at all (NaN). */
static int unilateral_dependent(unilateral_t *u, int m)
{
    double *L = u->N;
    for (int i = 0; i < m; i++) { u->dep[i] = 0; u->group[i] = -1; }
    for (int i = 0; i < m; i++) {
        const double diag = L[i * m + i];
        for (int k = 0; k <= i; k++) {
            if (k < i && u->dep[k]) { L[i * m + k] = 0.0; continue; }
            double s = L[i * m + k];
            for (int j = 0; j < k; j++) s -= L[i * m + j] * L[k * m + j];
            if (k == i) {
                if (isnan(s)) return -1;
                if (s <= UNILATERAL_PIVOT_RTOL * diag) {
                    u->dep[i] = 1;
                    L[i * m + i] = 0.0;
                } else L[i * m + i] = sqrt(s);
            } else L[i * m + k] = s / L[k * m + k];
        }
    }
    /* the basic solution: L z = r, L^T w = z over the independent rows, 0 on the others */
    for (int i = 0; i < m; i++) {
        if (u->dep[i]) { u->r[i] = 0.0; continue; }
        double s = u->r[i];
        for (int j = 0; j < i; j++) s -= L[i * m + j] * u->r[j];
        u->r[i] = s / L[i * m + i];
    }
    for (int i = m - 1; i >= 0; i--) {
        if (u->dep[i]) continue;
        u->r[i] /= L[i * m + i];
        for (int j = 0; j < i; j++) if (!u->dep[j]) u->r[j] -= L[i * m + j] * u->r[i];
    }
    /* a dependent row i: a_i = sum_k c_k a_k over the earlier independent rows, with
     * L_II^T c = L[i, I]; its group joins the rows with c_k != 0 */
    for (int i = 0; i < m; i++) {
        if (!u->dep[i]) continue;
        double cmax = 0.0;
        for (int k = i - 1; k >= 0; k--) {
            if (u->dep[k]) { u->c[k] = 0.0; continue; }
            double s = L[i * m + k];
            for (int j = k + 1; j < i; j++) if (!u->dep[j]) s -= L[j * m + k] * u->c[j];
            u->c[k] = s / L[k * m + k];
            if (fabs(u->c[k]) > cmax) cmax = fabs(u->c[k]);
        }
        int label = u->group[i] >= 0 ? u->group[i] : i;
        for (int k = 0; k < i; k++)
            if (!u->dep[k] && fabs(u->c[k]) > UNILATERAL_COEF_RTOL * cmax && u->group[k] >= 0
                && u->group[k] < label) label = u->group[k];
        for (int k = 0; k < i; k++)
            if (!u->dep[k] && fabs(u->c[k]) > UNILATERAL_COEF_RTOL * cmax) {
                const int old = u->group[k];
                for (int j = 0; j < m; j++) if (old >= 0 && u->group[j] == old) u->group[j] = label;
                u->group[k] = label;
            }
        u->group[i] = label;
    }
    return 0;
}

/* N = A A^T (lower part) and r = A F of Eq. (5)'s A at the last evaluation (dense: the
 * packed A scattered, the same sums). */
static void unilateral_normal(unilateral_t *u, const double *A, int n, int m)
{
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int j = 0; j < n; j++) s += A[i * n + j] * u->F[j];
        u->r[i] = s;
        for (int k = 0; k <= i; k++) {
            double c = 0.0;
            for (int j = 0; j < n; j++) c += A[i * n + j] * A[k * n + j];
            u->N[i * m + k] = c;
        }
    }
}

/* The release functions of the active rows at (t, q, qd) into g[rel_event[j]] (NaN where
 * Eq. (5) or the multipliers cannot be evaluated: no crossing is seen there). */
static void unilateral_release(unilateral_t *u, cdyn_ws_t *ws, const cdyn_run_t *run,
                               double t, const double *q, const double *qd, const double *p,
                               double *g)
{
    const cdyn_model_t *md = ws->md;
    const int n = md->n, m = md->m, mass = md->mass;
    int ok = uk_acceleration(ws, run, t, q, qd, p, u->qdd) == 0, dependent = 0;
    const double *A = ok ? ws_dense_A(ws) : NULL;
    ok = ok && A;   /* out of memory: no crossing seen here, as for a failed evaluation */
    if (ok) {
        /* F = M q_ddot - Q with M as uk_acceleration left it (identity, diagonal, dense) */
        for (int i = 0; i < n; i++) {
            double s;
            if (mass == 0) s = u->qdd[i];
            else if (mass == 1) s = ws->M[i] * u->qdd[i];
            else {
                s = 0.0;
                for (int j = 0; j < n; j++) s += ws->M[i * n + j] * u->qdd[j];
            }
            u->F[i] = s - ws->Q[i];
        }
        unilateral_normal(u, A, n, m);
        for (int i = 0; i < m; i++) u->c[i] = u->N[i * m + i];  /* the diagonal */
        dependent = cholesky(m, u->N, u->N) != 0;
        for (int i = 0; i < m && !dependent; i++)
            if (u->N[i * m + i] * u->N[i * m + i] <= UNILATERAL_PIVOT_RTOL * u->c[i])
                dependent = 1;
        if (!dependent) cho_solve(m, u->N, u->r, u->r);
        else {
            unilateral_normal(u, A, n, m);
            ok = unilateral_dependent(u, m) == 0;
        }
    }
    for (int j = 0; j < md->nrel; j++) {
        const int row = md->rel_row[j];
        double value = ok ? u->r[row] : NAN;
        if (ok && dependent && u->group[row] >= 0) {
            value = 0.0;  /* the group's summed multiplier, over its unilateral rows */
            for (int i = 0; i < md->nrel; i++)
                if (u->group[md->rel_row[i]] == u->group[row]) value += u->r[md->rel_row[i]];
        }
        g[md->rel_event[j]] = value;
    }
}
