/* cdyn compiled backend: the rank-calibrated Moore-Penrose solve of dependent constraints
 * (included after uk_dop853.c; uk_acceleration calls it when run->calibrated_rank > 0).
 *
 * The rule is engine/numeric/dynamics.py's ConstrainedDynamics._min_norm_solve for a
 * calibration of kind "redundant", with the rank r0 and the scale sigma_1(B_0) found at the
 * consistent initial state handed in through the run struct (the calibration itself, an
 * SVD of B_0 = A M^-1/2 at t0 with cut-off RANK_RCOND, and the consistency test of
 * A q_ddot = b there, stay in Python, done once per run on the library's own terms):
 *
 *   s = the singular values of B = A L^-T at the state (one-sided Jacobi on B^T),
 *   scale = max(max s, sigma_1(B_0)),
 *   rank = #{s_j > RANK_RCOND * scale}       < r0: a rank loss              (ST_RANK_CHANGED)
 *   kept = #{s_j > REDUNDANT_RCOND * scale}  > r0: the rank rose above r0   (ST_RANK_CHANGED)
 *   else y = sum over the r0 largest s_j of g_j (v_j . r) / s_j^2: B^+ r at rank r0, so the
 *   drift-sized singular values of constraints dependent on the manifold only are dropped.
 *
 * At every accepted state the margin sigma_r0 / scale is compared with RANK_LOSS_RCOND, as
 * the Python driver does (ConstrainedDynamics.rank_margin): the drivers call
 * rank_accepted right after the evaluation at the step's end (DOP853, RK45: the FSAL
 * stage at y_new; Radau: f at the accepted y_new), so the margin is that state's.
 *
 * The Gram matrix's Cholesky fast path is never taken for such a set (as in Python: K is
 * singular on the manifold and near-singular off it). A rank change is reported with the
 * state (err_t, err_y); the Python side evaluates its own rule there for the message.
 */

/* engine/numeric/dynamics.py's REDUNDANT_RCOND: singular values beyond r0 below this
 * fraction of the scale are drift; above it the rank has risen. */
#define REDUNDANT_RCOND 1e-4
/* ... and its RANK_LOSS_RCOND: an accepted state whose sigma_r0 falls below this fraction of
 * the scale is a rank loss (a singular configuration). */
#define RANK_LOSS_RCOND 1e-4

/* y (n) = B^+ r at the calibrated rank (see the file comment); G = B^T (n x m, column j at
 * G[k * m + j]) and V are overwritten; *margin = sigma_r0 / scale. 0 or ST_RANK_CHANGED. */
static int rank_pinv_solve(const cdyn_run_t *run, int n, int m, double *G, double *V,
                           const double *r, double *y, double *margin)
{
    const int r0 = run->calibrated_rank;
    double s[m > 0 ? m : 1];
    int order[m > 0 ? m : 1];
    jacobi_orthogonalize(n, m, G, V);
    double smax = 0.0;
    for (int j = 0; j < m; j++) {
        double s2 = 0.0;
        for (int k = 0; k < n; k++) s2 += G[k * m + j] * G[k * m + j];
        s[j] = sqrt(s2);
        if (s[j] > smax) smax = s[j];
        /* insertion into the descending order of the singular values */
        int i = j;
        while (i > 0 && s[order[i - 1]] < s[j]) { order[i] = order[i - 1]; i--; }
        order[i] = j;
    }
    const double scale = fmax(smax, run->rank_scale);
    int rank = 0, kept = 0;
    for (int j = 0; j < m; j++) {
        rank += scale > 0.0 && s[j] > RANK_RCOND * scale;
        kept += scale > 0.0 && s[j] > REDUNDANT_RCOND * scale;
    }
    *margin = scale > 0.0 ? s[order[r0 - 1]] / scale : 0.0;
    if (rank < r0 || kept > r0) return ST_RANK_CHANGED;
    for (int k = 0; k < n; k++) y[k] = 0.0;
    for (int u = 0; u < r0; u++) {
        const int j = order[u];
        double vr = 0.0;
        for (int i = 0; i < m; i++) vr += V[i * m + j] * r[i];
        const double coef = vr / (s[j] * s[j]);
        for (int k = 0; k < n; k++) y[k] += G[k * m + j] * coef;
    }
    return 0;
}

/* The rank test of an accepted state y at t (its evaluation was the last one): 0, or
 * ST_RANK_CHANGED with the state [q, q_dot] in err_y and t in run->err_t. Nothing to test
 * without a calibration (full rank: the Python audit replays suspect intervals). */
static int rank_accepted(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                         const double *p, double *err_y)
{
    if (!run->calibrated_rank || !(ws->rank_margin < RANK_LOSS_RCOND)) return 0;
    run->err_t = t;
    if (run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY)
        cv_full_state(ws, run, t, y, p, err_y);
    else memcpy(err_y, y, sizeof(double) * CDYN_NY(ws->md));
    return ST_RANK_CHANGED;
}
