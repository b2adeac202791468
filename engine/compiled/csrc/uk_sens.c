/* cdyn compiled backend: forward sensitivities integrated beside the state.
 *
 * The C twin of engine/formulations/sensitivity.py with the derivatives of
 * engine/numeric/sensitivity.py. A run with sensitivities of k targets integrates
 * y = [q, q_dot(, W), S / sigma] with S (2n x k) = d[q; q_dot]/d(targets) stored target by
 * target (column j at y[2n + nw + 2n j]); sigma is 1 when S is in the error control, else
 * a large scale that makes its share of the error norm negligible (OUT_OF_ERROR_CONTROL_
 * SCALE of the Python formulation). Its rate is
 *
 *     S_q' = S_q_dot,     S_q_dot' = X,     K X = R0_y S + R0_p P,
 *
 * K = [M -A^T; A 0] the KKT matrix of Gauss's principle at the state, R0 the generated
 * derivatives of its rows at (q_ddot, lam) (cdyn_sens_fn; Baumgarte's correction of b is
 * added here from the generated constraint derivatives) and P (np x k) = dp/d(targets) at
 * the run's parameters (Python's ParameterChain; a zero column for an initial value).
 * lam comes from the same factorisation: K [x; lam] = [Q; b] (A of full rank: the run's
 * calibrated rank is refused in Python, where the KKT matrix is singular).
 *
 * Under projection, after each projected state S is projected onto the linearised
 * constraints, S_q onto phi_q S_q + phi_p P = 0, then S_q_dot onto g_q S_q + g_q_dot S_q_dot
 * + g_p P = 0, each the M-weighted smallest change (project_sensitivities in Python).
 *
 * The drivers see the sensitivities only through the descriptor: cdyn_sens_attach copies a
 * model's descriptor with ns = 2 n k (CDYN_NY then covers S: every driver's state, error
 * norm, samples and dense output include it) and the settings below; rhs() calls
 * sens_rate after f's first 2n + nw entries and project_state() calls sens_project. A
 * plain descriptor has ns = 0, so a run without sensitivities runs none of this.
 */

struct cdyn_sens {
    cdyn_sens_model_t fns;
    int k;              /* targets */
    double sigma;       /* y holds S / sigma */
    double *P;          /* dp/d(targets), np x k row-major */
    /* scratch, sized by the model and k */
    double *K;          /* (n + m)^2: the KKT matrix, then its LU factors */
    int *piv;           /* n + m */
    double *R0;         /* (n + m) x (2n + np) */
    double *C;          /* the constraint derivatives (cdyn_sens_model_t) */
    double *S;          /* 2n x k */
    double *rhs0, *lam; /* n + m, m */
    double *M, *Q, *A, *b;  /* the terms at a projected state: n*n (or n), n, m*n, m */
    double *Md;         /* n*n: M dense, then its Cholesky factor */
    double *W;          /* n x m: M^-1 J^T */
    double *G;          /* m x m: J M^-1 J^T, then its factor */
    double *r;          /* m x k */
    double *col;        /* n + m */
};

/* LU with partial pivoting of the d x d row-major A in place; -1 at an exact zero or
 * non-finite pivot (the KKT matrix is singular). */
static int sens_lu(int d, double *A, int *piv)
{
    for (int c = 0; c < d; c++) {
        int best = c;
        for (int i = c + 1; i < d; i++)
            if (fabs(A[i * d + c]) > fabs(A[best * d + c])) best = i;
        piv[c] = best;
        if (!(A[best * d + c] != 0.0) || !isfinite(A[best * d + c])) return -1;
        if (best != c)
            for (int j = 0; j < d; j++) {
                double tmp = A[c * d + j]; A[c * d + j] = A[best * d + j]; A[best * d + j] = tmp;
            }
        for (int i = c + 1; i < d; i++) {
            double l = A[i * d + c] /= A[c * d + c];
            for (int j = c + 1; j < d; j++) A[i * d + j] -= l * A[c * d + j];
        }
    }
    return 0;
}

/* Solve with sens_lu's factors, b (d) in place. */
static void sens_lu_solve(int d, const double *LU, const int *piv, double *b)
{
    /* the factorisation swapped whole rows (its multipliers too): every swap first */
    for (int c = 0; c < d; c++)
        if (piv[c] != c) { double tmp = b[c]; b[c] = b[piv[c]]; b[piv[c]] = tmp; }
    for (int c = 0; c < d; c++)
        for (int i = c + 1; i < d; i++) b[i] -= LU[i * d + c] * b[c];
    for (int i = d - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < d; j++) s -= LU[i * d + j] * b[j];
        b[i] = s / LU[i * d + i];
    }
}

/* M (as a model's terms write it for its mass kind: the identity, its diagonal or dense
 * row-major) into the dense n x n D. */
static void sens_dense_mass(const cdyn_model_t *md, const double *M, double *D)
{
    const int n = md->n;
    for (int i = 0; i < n * n; i++) D[i] = md->mass == 2 ? M[i] : 0.0;
    if (md->mass != 2)
        for (int i = 0; i < n; i++) D[i * n + i] = md->mass == 0 ? 1.0 : M[i];
}

/* S (2n x k) from the state y. */
static void sens_load(const cdyn_model_t *md, const struct cdyn_sens *s, const double *y)
{
    const int n2 = 2 * md->n, off = 2 * md->n + md->nw;
    for (int j = 0; j < s->k; j++)
        for (int i = 0; i < n2; i++) s->S[i * s->k + j] = y[off + j * n2 + i] * s->sigma;
}

/* The sensitivities' rate into f[2n + nw ...] at (t, y), with ws holding the terms of
 * Eq. (5) at y (uk_acceleration, b as the formulation corrects it) and f[n..2n) q_ddot.
 * 0 or ST_ACC_NONFINITE (a singular KKT matrix or a non-finite rate). */
static int sens_rate(cdyn_ws_t *ws, const cdyn_run_t *run, double t, const double *y,
                     const double *p, double *f)
{
    const cdyn_model_t *md = ws->md;
    struct cdyn_sens *s = md->sens;
    const int n = md->n, m = md->m, h = md->h, np = md->np, k = s->k, N = n + m;
    const int nx = 2 * n + np, off = 2 * n + md->nw;
    const double *q = y, *qd = y + n, *qdd = f + n;
    /* K = [M -A^T; A 0] (A dense: the packed A scattered, its zeros +0.0 as before) */
    double *K = s->K;
    const double *A = ws_dense_A(ws);
    if (!A) return ST_NO_MEMORY;
    sens_dense_mass(md, ws->M, s->Md);
    for (int i = 0; i < N * N; i++) K[i] = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) K[i * N + j] = s->Md[i * n + j];
    for (int i = 0; i < m; i++)
        for (int j = 0; j < n; j++) {
            K[(n + i) * N + j] = A[i * n + j];
            K[j * N + n + i] = -A[i * n + j];
        }
    if (sens_lu(N, K, s->piv)) return ST_ACC_NONFINITE;
    /* lam from K [x; lam] = [Q; b] */
    if (m > 0) {
        memcpy(s->rhs0, ws->Q, sizeof(double) * n);
        memcpy(s->rhs0 + n, ws->b, sizeof(double) * m);
        sens_lu_solve(N, K, s->piv, s->rhs0);
        memcpy(s->lam, s->rhs0 + n, sizeof(double) * m);
    }
    /* zeroed each time: Baumgarte's correction below adds to entries kkt never writes
     * (its structural zeros) */
    memset(s->R0, 0, sizeof(double) * N * nx);
    s->fns.kkt(t, q, qd, p, qdd, s->lam, s->R0);
    if (m > 0 && run->formulation == CDYN_FORMULATION_BAUMGARTE) {
        /* d(b - 2 alpha phi_dot - beta^2 phi) and d(b - alpha psi): rows n + i of R0 */
        const double alpha = run->alpha, beta = run->beta;
        s->fns.constraint_derivatives(t, q, qd, p, s->C);
        const double *phi_q = s->C, *phi_p = phi_q + h * n, *g_q = phi_p + h * np;
        const double *g_v = g_q + m * n, *g_p = g_v + m * n;
        for (int i = 0; i < m; i++) {
            double *row = s->R0 + (n + i) * nx;
            const double a = i < h ? 2.0 * alpha : alpha, b2 = i < h ? beta * beta : 0.0;
            for (int j = 0; j < n; j++) {
                row[j] -= a * g_q[i * n + j] + (i < h ? b2 * phi_q[i * n + j] : 0.0);
                row[n + j] -= a * g_v[i * n + j];
            }
            for (int j = 0; j < np; j++)
                row[2 * n + j] -= a * g_p[i * np + j] + (i < h ? b2 * phi_p[i * np + j] : 0.0);
        }
    }
    sens_load(md, s, y);
    /* one column of X per target: K x = R0_y S_j + R0_p P_j */
    for (int c = 0; c < k; c++) {
        for (int i = 0; i < N; i++) {
            const double *row = s->R0 + i * nx;
            double acc = 0.0;
            for (int j = 0; j < 2 * n; j++) acc += row[j] * s->S[j * k + c];
            for (int j = 0; j < np; j++) acc += row[2 * n + j] * s->P[j * k + c];
            s->col[i] = acc;
        }
        sens_lu_solve(N, K, s->piv, s->col);
        double *out = f + off + c * 2 * n;
        for (int i = 0; i < n; i++) {
            out[i] = s->S[(n + i) * k + c] / s->sigma;
            out[n + i] = s->col[i] / s->sigma;
            if (!isfinite(out[n + i])) return ST_ACC_NONFINITE;
        }
    }
    return 0;
}

/* The rows x k block dX (n x k) = -M^-1 J^T (J M^-1 J^T)^-1 r with Md holding the Cholesky
 * factor of M: the M-weighted smallest change with J dX = -r, added to X (rows of stride
 * k). J (rows x n) row-major. 0, or -1 when J M^-1 J^T is not positive definite. */
static int sens_weighted(struct cdyn_sens *s, int n, int rows, int k, const double *J,
                         double *X)
{
    double *col = s->col;
    for (int i = 0; i < rows; i++) {       /* column i of W = M^-1 J^T */
        for (int j = 0; j < n; j++) col[j] = J[i * n + j];
        cho_solve(n, s->Md, col, col);
        for (int j = 0; j < n; j++) s->W[j * rows + i] = col[j];
    }
    for (int i = 0; i < rows; i++)
        for (int l = 0; l < rows; l++) {
            double acc = 0.0;
            for (int j = 0; j < n; j++) acc += J[i * n + j] * s->W[j * rows + l];
            s->G[i * rows + l] = acc;
        }
    if (cholesky(rows, s->G, s->G)) return -1;
    for (int c = 0; c < k; c++) {
        for (int i = 0; i < rows; i++) col[i] = s->r[i * k + c];
        cho_solve(rows, s->G, col, col);
        for (int j = 0; j < n; j++) {
            double acc = 0.0;
            for (int i = 0; i < rows; i++) acc += s->W[j * rows + i] * col[i];
            X[j * k + c] -= acc;
        }
    }
    return 0;
}

/* S of y (projected state [q, q_dot] at t) projected onto the linearised constraints
 * (see the file's comment); 0 or ST_M_NOT_PD. */
static int sens_project(cdyn_ws_t *ws, double t, double *y, const double *p)
{
    const cdyn_model_t *md = ws->md;
    struct cdyn_sens *s = md->sens;
    const int n = md->n, m = md->m, h = md->h, np = md->np, k = s->k;
    const int n2 = 2 * n, off = 2 * n + md->nw;
    const double *q = y, *qd = y + n;
    md->terms(t, q, qd, p, s->M, s->Q, s->A, s->b);
    sens_dense_mass(md, s->M, s->Md);
    if (cholesky(n, s->Md, s->Md)) return ST_M_NOT_PD;
    s->fns.constraint_derivatives(t, q, qd, p, s->C);
    const double *phi_q = s->C, *phi_p = phi_q + h * n, *g_q = phi_p + h * np;
    const double *g_v = g_q + m * n, *g_p = g_v + m * n;
    sens_load(md, s, y);
    double *Sq = s->S, *Sv = s->S + n * k;
    if (h > 0) {  /* r = phi_q S_q + phi_p P */
        for (int i = 0; i < h; i++)
            for (int c = 0; c < k; c++) {
                double acc = 0.0;
                for (int j = 0; j < n; j++) acc += phi_q[i * n + j] * Sq[j * k + c];
                for (int j = 0; j < np; j++) acc += phi_p[i * np + j] * s->P[j * k + c];
                s->r[i * k + c] = acc;
            }
        if (sens_weighted(s, n, h, k, phi_q, Sq)) return 0;  /* dependent rows: left */
    }
    for (int i = 0; i < m; i++)   /* r = g_q S_q + g_q_dot S_q_dot + g_p P */
        for (int c = 0; c < k; c++) {
            double acc = 0.0;
            for (int j = 0; j < n; j++)
                acc += g_q[i * n + j] * Sq[j * k + c] + g_v[i * n + j] * Sv[j * k + c];
            for (int j = 0; j < np; j++) acc += g_p[i * np + j] * s->P[j * k + c];
            s->r[i * k + c] = acc;
        }
    if (sens_weighted(s, n, m, k, g_v, Sv)) return 0;
    for (int j = 0; j < k; j++)
        for (int i = 0; i < n2; i++) {
            double v = s->S[i * k + j];
            if (isfinite(v)) y[off + j * n2 + i] = v / s->sigma;
        }
    return 0;
}

/* ---- exported ----------------------------------------------------------------------------- */

/* A copy of the descriptor md for a run with the sensitivities of k targets: sm the
 * sensitivity library's functions, P (np x k, row-major) dp/d(targets), sigma the scale of
 * S in the state. One allocation (cdyn_sens_detach frees it); NULL when out of memory or
 * sm was generated for another model (sizes) or header version. */
cdyn_model_t *cdyn_sens_attach(const cdyn_model_t *md, const cdyn_sens_model_t *sm, int k,
                               const double *P, double sigma)
{
    if (sm->abi != CDYN_MODEL_ABI || sm->n != md->n || sm->m != md->m || sm->h != md->h
            || sm->np != md->np || k <= 0)
        return NULL;
    const size_t n = md->n, m = md->m, h = md->h, np = md->np, N = n + m, kk = k;
    /* terms' A output: packed (a_size) or dense */
    const size_t a = md->a_packed ? (size_t)md->a_size : m * n;
    const size_t doubles = np * kk + N * N + N * (2 * n + np)
        + (h * n + h * np + 2 * m * n + m * np) + 2 * n * kk + N + m
        + n * n + n + a + m + n * n + n * m + m * m + m * kk + N + 32;
    cdyn_model_t *out = calloc(1, sizeof(cdyn_model_t) + sizeof(struct cdyn_sens)
                                  + sizeof(double) * doubles + sizeof(int) * (N + 1));
    if (!out) return NULL;
    *out = *md;
    struct cdyn_sens *s = (struct cdyn_sens *)(out + 1);
    double *d = (double *)(s + 1);
    s->fns = *sm;
    s->k = k;
    s->sigma = sigma;
    s->P = ws_doubles(&d, np * kk);
    memcpy(s->P, P, sizeof(double) * np * kk);
    s->K = ws_doubles(&d, N * N);
    s->R0 = ws_doubles(&d, N * (2 * n + np));
    s->C = ws_doubles(&d, h * n + h * np + 2 * m * n + m * np);
    s->S = ws_doubles(&d, 2 * n * kk);
    s->rhs0 = ws_doubles(&d, N);
    s->lam = ws_doubles(&d, m);
    s->M = ws_doubles(&d, n * n); s->Q = ws_doubles(&d, n);
    s->A = ws_doubles(&d, a); s->b = ws_doubles(&d, m);
    s->Md = ws_doubles(&d, n * n);
    s->W = ws_doubles(&d, n * m);
    s->G = ws_doubles(&d, m * m);
    s->r = ws_doubles(&d, m * kk);
    s->col = ws_doubles(&d, N);
    s->piv = (int *)d;
    out->ns = (int)(2 * n * kk);
    out->sens = s;
    return out;
}

/* Free a copy made by cdyn_sens_attach. */
void cdyn_sens_detach(cdyn_model_t *md) { free(md); }
