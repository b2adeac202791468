/* cdyn compiled backend: the `projection` formulation (included after uk_cvel.c).
 *
 * After every accepted step the state y = [q, q_dot] is moved to the nearest point of the
 * constraint manifold in the mass-matrix norm, as engine/formulations/projection.py does
 * on the Python path:
 *   positions   q <- q - M^-1 Phi_q^T (Phi_q M^-1 Phi_q^T)^+ phi(q)        (Newton on phi = 0)
 *   velocities  q_dot <- q_dot - M^-1 A^T (A M^-1 A^T)^+ g(q, q_dot)         (g = [phi_dot; psi])
 * with A = d g / d q_dot (its first h rows are Phi_q) and M evaluated once per projection,
 * at the state the step ended in. Phi_q and M are frozen over the iterations (simplified
 * Newton): the correction after one step of size d is O(d^2), so an accepted step (d of the
 * order of the local error) lands on the manifold to rounding in one or two iterations.
 * The velocity rows are linear in q_dot for phi_dot; a nonholonomic psi may be nonlinear in
 * q_dot, which the same iteration handles.
 */

/* Iterations per projection (positions, then velocities). */
#define PROJ_MAX_ITER 3
/* A correction no larger than this (relative to 1 + max |x|) leaves a residual of the
 * order of its square: below rounding, so no further evaluation is needed. */
#define PROJ_QUADRATIC_STOP 1e-8
/* A projection whose last correction is still above this (relative) did not converge: it is
 * counted in run->n_proj_failed (the state is still the best iterate). */
#define PROJ_CONVERGED 1e-6

/* M^-1 v in place with M factored by proj_factor_mass. */
static void proj_mass_solve(cdyn_ws_t *ws, double *v)
{
    const int n = ws->md->n;
    if (ws->md->mass == 1)
        for (int i = 0; i < n; i++) v[i] /= ws->M[i];
    else if (ws->md->mass == 2)
        cho_solve(n, ws->L, v, v);
}

/* Factor M (already in ws->M): 0, or an ST_* code (M not finite / not positive definite). */
static int proj_factor_mass(cdyn_ws_t *ws)
{
    const int n = ws->md->n;
    if (ws->md->mass == 1) {
        for (int i = 0; i < n; i++) {
            if (!isfinite(ws->M[i])) return ST_M_NONFINITE;
            if (!(ws->M[i] > 0.0)) return ST_M_NOT_PD;
            ws->sq[i] = sqrt(ws->M[i]);
        }
    } else if (ws->md->mass == 2) {
        for (int i = 0; i < n * n; i++) if (!isfinite(ws->M[i])) return ST_M_NONFINITE;
        if (cholesky(n, ws->M, ws->L)) return ST_M_NOT_PD;
    }
    return 0;
}

/* dx (n) = M^-1 B^T (B M^-1 B^T)^+ r for B = the first k rows of A (k x n): the
 * M-weighted minimum-norm solution of B dx = r. The Gram matrix is solved by Cholesky
 * where it is well conditioned (the criterion of uk_acceleration), else by the SVD
 * pseudo-inverse of B L^-T. The dense path: A dense (ws_dense_A), the Gram matrix in
 * ws->K (mass 2, dense there) or ws->Kd, W = M^-1 B^T in ws->G, and ws->V, ws->w,
 * ws->yv; 0 or ST_NO_MEMORY (those buffers are allocated at the first dense
 * correction). */
static int proj_correction(cdyn_ws_t *ws, int k, const double *r, double *dx)
{
    const int n = ws->md->n, m = ws->md->m, mass = ws->md->mass;
    const double *A = ws_dense_A(ws);
    double *K = mass == 2 ? ws->K : ws_lazy(&ws->Kd, (size_t)m * m);
    if (!A || !K || ws_svd_buffers(ws)) return ST_NO_MEMORY;
    double col[n];
    for (int c = 0; c < k; c++) {                /* column c of W = M^-1 B^T */
        for (int i = 0; i < n; i++) col[i] = A[c * n + i];
        proj_mass_solve(ws, col);
        for (int i = 0; i < n; i++) ws->G[i * k + c] = col[i];
    }
    for (int i = 0; i < k; i++)
        for (int c = 0; c <= i; c++) {
            double s = 0.0;
            for (int j = 0; j < n; j++) s += A[i * n + j] * ws->G[j * k + c];
            K[i * k + c] = s;
        }
    int fast = 0;
    if (cholesky(k, K, K) == 0) {
        double dmin = K[0], dmax = K[0];
        for (int i = 1; i < k; i++) {
            double d = K[i * k + i];
            if (d < dmin) dmin = d;
            if (d > dmax) dmax = d;
        }
        fast = (dmin / dmax) * (dmin / dmax) > GRAM_MIN_RECIPROCAL_CONDITION;
    }
    if (fast) {
        ws->n_dense++;
        cho_solve(k, K, r, ws->w);
        for (int i = 0; i < n; i++) {
            double s = 0.0;
            for (int c = 0; c < k; c++) s += ws->G[i * k + c] * ws->w[c];
            dx[i] = s;
        }
        return 0;
    }
    ws->n_svd++;
    /* G = L^-1 B^T (n x k); y = pinv(G^T) r; dx = L^-T y */
    for (int c = 0; c < k; c++) {
        for (int i = 0; i < n; i++) {
            if (mass == 2) {
                double s = A[c * n + i];
                for (int j = 0; j < i; j++) s -= ws->L[i * n + j] * ws->G[j * k + c];
                ws->G[i * k + c] = s / ws->L[i * n + i];
            } else if (mass == 1) {
                ws->G[i * k + c] = A[c * n + i] / ws->sq[i];
            } else {
                ws->G[i * k + c] = A[c * n + i];
            }
        }
    }
    pinv_solve(n, k, ws->G, ws->V, r, ws->yv);
    if (mass == 2) {
        for (int i = n - 1; i >= 0; i--) {
            double s = ws->yv[i];
            for (int j = i + 1; j < n; j++) s -= ws->L[j * n + i] * dx[j];
            dx[i] = s / ws->L[i * n + i];
        }
    } else if (mass == 1) {
        for (int i = 0; i < n; i++) dx[i] = ws->yv[i] / ws->sq[i];
    } else {
        for (int i = 0; i < n; i++) dx[i] = ws->yv[i];
    }
    return 0;
}

/* ---- the envelope path: M identity or diagonal, m >= PROJ_ENVELOPE_MIN_M ------------- */

/* Constraints from which the projection solves A M^-1 A^T on its envelope, assembled
 * from A's nonzeros and factored once per projection, instead of the dense Gram matrix
 * of every iteration (O(k^2 n) each). Measured on the planar chain with diagonal M (time
 * per step, DOP853, both paths forced on one model): m = 2: 1.00x, 3: 1.02x, 4: 1.03x,
 * 6: 1.07x, 8: 1.08x, 16: 1.4x, 32: 2.9x faster on the envelope; the dense path is never
 * faster, so the threshold only keeps the smallest sets, where the gain is within the
 * noise, on the dense path's rounding (a diagonal M rounds A_ij / M_j differently on the
 * two paths; with M = I they agree bit for bit). cdyn_set_envelope_min_m overrides it
 * (the tests compare the two paths on one model). */
#define PROJ_ENVELOPE_MIN_M 6
static int proj_envelope_min_m = PROJ_ENVELOPE_MIN_M;

/* The threshold in force (a negative argument restores PROJ_ENVELOPE_MIN_M); returns the
 * previous one. */
int cdyn_set_envelope_min_m(int m)
{
    const int previous = proj_envelope_min_m;
    proj_envelope_min_m = m < 0 ? PROJ_ENVELOPE_MIN_M : m;
    return previous;
}

/* A simplified-Newton correction that shrinks by less than this factor against the last
 * one is slow (a frozen matrix far from the current state): A and M are rebuilt there. */
#define PROJ_SLOW_CONTRACTION 0.1
/* Iterations one rebuild adds to PROJ_MAX_ITER. */
#define PROJ_REBUILD_EXTRA_ITER 2

static int proj_uses_envelope(const cdyn_model_t *md)
{
    return md->mass != 2 && md->m >= proj_envelope_min_m;
}

/* K = A M^-1 A^T (m x m, stride m) on its envelope (row i from k_first[i]) from A's
 * structural nonzeros, factored in place by the envelope Cholesky; the rows factored
 * (m when positive definite: a leading block of the factor is the factor of the leading
 * block of K, so the positions' h rows share it). O(nnz * column count + envelope). */
static int proj_envelope_factor(cdyn_ws_t *ws)
{
    const cdyn_model_t *md = ws->md;
    const int m = md->m, *first = md->k_first, *ai = ws->ai;
    const long *kb = ws->kb;
    const double *A = ws->A;
    double *K = ws->K;
    for (int i = 0; i < m; i++)
        for (int k = first[i]; k <= i; k++) K[kb[i] + k] = 0.0;
    for (int e = 0; e < md->nnz; ) {
        const int j = md->nz_col[e];
        int e1 = e;
        while (e1 < md->nnz && md->nz_col[e1] == j) e1++;
        const double inv = md->mass == 1 ? 1.0 / ws->M[j] : 1.0;
        for (int u = e; u < e1; u++)
            for (int v = e; v < e1; v++) {
                const int i = md->nz_row[u], k = md->nz_row[v];
                if (k <= i) K[kb[i] + k] += A[ai[u]] * A[ai[v]] * inv;
            }
        e = e1;
    }
    for (int i = 0; i < m; i++) {
        double *Ki = K + kb[i];
        for (int k = first[i]; k <= i; k++) {
            const double *Kk = K + kb[k];
            double s = Ki[k];
            for (int j = (first[i] > first[k] ? first[i] : first[k]); j < k; j++)
                s -= Ki[j] * Kk[j];
            if (k == i) {
                if (!(s > 0.0)) return i;   /* not positive definite (or NaN) from row i */
                Ki[i] = sqrt(s);
            } else {
                Ki[k] = s / Kk[k];
            }
        }
    }
    return m;
}

/* dx (n) = M^-1 B^T (B M^-1 B^T)^-1 r for B = the first k rows of A, with the envelope
 * factor of proj_envelope_factor; 0, or -1 when its leading k rows are not factored or
 * ill-conditioned (the criterion of uk_acceleration): the caller then takes the dense
 * path. Uses ws->w. */
static int proj_envelope_correction(cdyn_ws_t *ws, int k, int factored, const double *r,
                                    double *dx)
{
    const cdyn_model_t *md = ws->md;
    const int n = md->n, *first = md->k_first;
    const long *kb = ws->kb;
    const double *K = ws->K;
    if (factored < k) return -1;
    double dmin = K[0], dmax = K[0];
    for (int i = 1; i < k; i++) {
        const double d = K[kb[i] + i];
        if (d < dmin) dmin = d;
        if (d > dmax) dmax = d;
    }
    if (!((dmin / dmax) * (dmin / dmax) > GRAM_MIN_RECIPROCAL_CONDITION)) return -1;
    double *w = ws->w;
    for (int i = 0; i < k; i++) {            /* L z = r, then L^T w = z */
        double s = r[i];
        for (int j = first[i]; j < i; j++) s -= K[kb[i] + j] * w[j];
        w[i] = s / K[kb[i] + i];
    }
    for (int i = k - 1; i >= 0; i--) {
        w[i] /= K[kb[i] + i];
        for (int j = first[i]; j < i; j++) w[j] -= K[kb[i] + j] * w[i];
    }
    for (int j = 0; j < n; j++) dx[j] = 0.0;
    for (int e = 0; e < md->nnz; e++) {      /* dx = M^-1 B^T w over B's nonzeros */
        const int i = md->nz_row[e], j = md->nz_col[e];
        if (i < k) dx[j] += ws->A[ws->ai[e]] * w[i];
    }
    if (md->mass == 1)
        for (int j = 0; j < n; j++) dx[j] /= ws->M[j];
    ws->n_envelope++;
    return 0;
}

static double proj_max_abs(const double *x, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; i++) if (fabs(x[i]) > s) s = fabs(x[i]);
    return s;
}

/* Iterate x <- x - dx on the residual rows [first, first + k) of the constraints' output
 * (phi when x is q, g when x is q_dot); 1 when the last correction converged, 0 when not,
 * -1 when the dense path's buffers could not be allocated. */
static int proj_iterate(cdyn_ws_t *ws, double t, double *y, const double *p, int k,
                        int velocities)
{
    const cdyn_model_t *md = ws->md;
    const int n = md->n;
    double *x = velocities ? y + n : y;
    const double scale = 1.0 + proj_max_abs(x, n);
    double dx[n];
    double moved = 0.0, last = INFINITY;
    const int envelope = proj_uses_envelope(md);
    int iterations = PROJ_MAX_ITER, rebuilt = 0;
    for (int it = 0; it < iterations; it++) {
        md->constraints(t, y, y + n, p, ws->phi, ws->g);
        const double *r = velocities ? ws->g : ws->phi;
        if (proj_max_abs(r, k) == 0.0) return 1;
        if (envelope && !ws->proj_factored) {
            ws->proj_rows = proj_envelope_factor(ws);
            ws->proj_factored = 1;
        }
        if (!envelope || proj_envelope_correction(ws, k, ws->proj_rows, r, dx)) {
            if (proj_correction(ws, k, r, dx)) return -1;   /* out of memory */
            /* refactored before its next use, as when the dense path shared K */
            ws->proj_factored = 0;
        }
        for (int i = 0; i < n; i++) x[i] -= dx[i];
        moved = proj_max_abs(dx, n);
        if (moved <= PROJ_QUADRATIC_STOP * scale) return 1;
        if (envelope && !rebuilt && moved > PROJ_SLOW_CONTRACTION * last) {
            /* slow: the frozen A, M are too far from here; rebuild them at this state */
            md->terms(t, y, y + n, p, ws->M, ws->Q, ws->A, ws->b);
            if (proj_factor_mass(ws)) return 0;
            ws->proj_factored = 0;
            rebuilt = 1;
            iterations += PROJ_REBUILD_EXTRA_ITER;
        }
        last = moved;
    }
    return moved <= PROJ_CONVERGED * scale;
}

/* Project y = [q, q_dot] (2n) at t onto phi = 0, then [phi_dot; psi] = 0, in place.
 * 0 (counted in run->n_projections; a non-converged one also in run->n_proj_failed), or an
 * ST_* code when M cannot be factored; a non-finite result leaves y unchanged (counted as
 * failed). */
static int project_state(cdyn_ws_t *ws, cdyn_run_t *run, double t, double *y, const double *p)
{
    const cdyn_model_t *md = ws->md;
    if (md->m == 0) return 0;
    const int ny = CDYN_NY(md);
    double saved[ny];
    memcpy(saved, y, sizeof(double) * ny);
    md->terms(t, y, y + md->n, p, ws->M, ws->Q, ws->A, ws->b);
    int st = proj_factor_mass(ws);
    if (st) return st;
    ws->proj_factored = 0;   /* K is factored at the first correction (envelope path) */
    int ok = 1, it;
    if (md->h > 0) {
        if ((it = proj_iterate(ws, t, y, p, md->h, 0)) < 0) return ST_NO_MEMORY;
        ok &= it;
    }
    if ((it = proj_iterate(ws, t, y, p, md->m, 1)) < 0) return ST_NO_MEMORY;
    ok &= it;
    for (int i = 0; i < ny; i++) {
        if (!isfinite(y[i])) {
            memcpy(y, saved, sizeof(double) * ny);
            ok = 0;
            break;
        }
    }
    run->n_projections++;
    if (!ok) run->n_proj_failed++;
    /* the sensitivities follow the projection's derivative at the projected state */
    if (md->ns && ok) return sens_project(ws, t, y, p);
    return 0;
}
