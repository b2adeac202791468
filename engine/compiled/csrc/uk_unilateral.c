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
 * Every other library runs none of this code.
 */

/* Scratch of the release functions of one driver call (unilateral_new; NULL when the
 * model has no release rows). */
typedef struct {
    double *qdd, *F;     /* n */
    double *N, *r;       /* m*m, m */
} unilateral_t;

static void unilateral_free(unilateral_t *u)
{
    if (!u) return;
    free(u->qdd); free(u->F); free(u->N); free(u->r);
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
    if (!u->qdd || !u->F || !u->N || !u->r) {
        unilateral_free(u);
        *status = ST_NO_MEMORY;
        return NULL;
    }
    return u;
}

/* The release functions of the active rows at (t, q, qd) into g[rel_event[j]] (NaN where
 * Eq. (5) or the multipliers cannot be evaluated: no crossing is seen there). */
static void unilateral_release(unilateral_t *u, cdyn_ws_t *ws, const cdyn_run_t *run,
                               double t, const double *q, const double *qd, const double *p,
                               double *g)
{
    const cdyn_model_t *md = ws->md;
    const int n = md->n, m = md->m, mass = md->mass;
    int ok = uk_acceleration(ws, run, t, q, qd, p, u->qdd) == 0;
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
        /* N = A A^T (lower part), r = A F */
        for (int i = 0; i < m; i++) {
            double s = 0.0;
            for (int j = 0; j < n; j++) s += ws->A[i * n + j] * u->F[j];
            u->r[i] = s;
            for (int k = 0; k <= i; k++) {
                double c = 0.0;
                for (int j = 0; j < n; j++) c += ws->A[i * n + j] * ws->A[k * n + j];
                u->N[i * m + k] = c;
            }
        }
        ok = cholesky(m, u->N, u->N, NULL) == 0;
        if (ok) cho_solve(m, u->N, NULL, u->r, u->r);
    }
    for (int j = 0; j < md->nrel; j++)
        g[md->rel_event[j]] = ok ? u->r[md->rel_row[j]] : NAN;
}
