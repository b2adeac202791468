/* cdyn compiled backend: the 3-stage Radau IIA method of order 5 (RADAU5).
 *
 * Included by cdyn_drivers.c after uk_dop853.c (it uses that file's workspace, rhs(),
 * rms() and status codes). The method and its implementation strategy are those of
 * Hairer & Wanner, Solving Ordinary Differential Equations II, Sec. IV.8:
 *
 *   - the collocation system for the stage increments Z (3 x ny) is transformed with
 *     T^-1 A^-1 T = diag(mu_real, [[alpha, -beta], [beta, alpha]]), so one simplified
 *     Newton iteration needs one real LU of (mu_real/h I - J) and one complex LU of
 *     ((alpha + i beta)/h I - J), both kept while the Jacobian J and h are kept;
 *   - the Newton iteration stops on the estimated contraction rate (Eq. 8.10-8.14);
 *   - the embedded error estimate of order 3 is filtered by (mu_real/h I - J)^-1, and
 *     after a rejected step once more through f (Eq. 8.19-8.20);
 *   - the step size follows Gustafsson's predictive controller (Eq. 8.25);
 *   - the dense output is the collocation polynomial (cubic), used both for sampling
 *     and for the starting guess of the next step's Newton iteration.
 *
 * The decisions (when to refactor, when to recompute J, safety factor, Newton tolerance,
 * initial step) follow scipy's radau.py, so this integrator and the Python driver's
 * scipy.integrate.Radau take comparable step sequences (tests/test_backends.py), except at
 * tight tolerances, where a Newton iteration stalled at the rounding noise of f is kept
 * instead of halving h (RADAU_NEWTON_NOISE: scipy's Radau there takes ~4x the steps).
 *
 * The Jacobian of the first-order system is the caller's (a callback), else analytic when
 * the model's descriptor has acc_jac (d q_ddot/d q and d q_ddot/d q_dot from the symbolic
 * Eq. 5), and finite differences otherwise, or where the analytic one is not finite.
 *
 * Where the model's accelerations are banded (an unconstrained chain of springs), the
 * Jacobian is computed in column groups and each Newton system solved through its banded
 * n x n Schur complement instead (uk_banded.c; r->band): the dense arrays are then never
 * allocated.
 */

#include <complex.h>

/* Nodes c_i of Radau IIA (order 5): (4 - sqrt 6)/10, (4 + sqrt 6)/10, 1. */
#define RADAU_S6 2.449489742783178098197284074705891391965947480656670128432692567
static const double radau_c[3] = {(4.0 - RADAU_S6) / 10.0, (4.0 + RADAU_S6) / 10.0, 1.0};
/* Error estimate weights (Hairer-Wanner (8.19) scaled by 1/gamma0): (-13 -+ 7 sqrt 6)/3, -1/3. */
static const double radau_e[3] = {(-13.0 - 7.0 * RADAU_S6) / 3.0, (-13.0 + 7.0 * RADAU_S6) / 3.0,
                                  -1.0 / 3.0};
/* Eigenvalues of A^-1: the real one, and the complex pair alpha -+ i beta. Written with the
 * cube roots of 3 as in Hairer-Wanner (the literal values below are 3^(1/3), 3^(2/3)). */
#define RADAU_CBRT3 1.442249570307408382321638310780109588391869253499350577546416194
#define RADAU_CBRT9 2.080083823051904114530056824357885386337805340373262109697591
static const double radau_mu_real = 3.0 + RADAU_CBRT9 - RADAU_CBRT3;
static const double radau_mu_alpha = 3.0 + 0.5 * (RADAU_CBRT3 - RADAU_CBRT9);
/* beta = (3^(5/6) + 3^(7/6)) / 2 = (sqrt 3 / 2) (3^(1/3) + 3^(2/3)). */
#define RADAU_SQRT3 1.732050807568877293527446341505872366942805253810380628055806979
static const double radau_mu_beta = 0.5 * RADAU_SQRT3 * (RADAU_CBRT3 + RADAU_CBRT9);
/* Transformation T and its inverse (A^-1 = T Lambda T^-1), in the normalisation of the
 * published RADAU5 code as used by scipy's radau.py (row 3 of T is [1, 1, 0]). */
static const double radau_T[3][3] = {
    {0.09443876248897524, -0.14125529502095421, 0.03002919410514742},
    {0.25021312296533332, 0.20412935229379994, -0.38294211275726192},
    {1.0, 1.0, 0.0}};
static const double radau_TI[3][3] = {
    {4.17871859155190428, 0.32768282076106237, 0.52337644549944951},
    {-4.17871859155190428, -0.32768282076106237, 0.47662355450055044},
    {0.50287263494578682, -2.57192694985560522, 0.59603920482822492}};
/* Dense output: y(t_old + x h) = y_old + sum_k Q_k x^(k+1), Q = Z^T P (collocation cubic). */
static const double radau_P[3][3] = {
    {13.0 / 3.0 + 7.0 * RADAU_S6 / 3.0, -23.0 / 3.0 - 22.0 * RADAU_S6 / 3.0, 10.0 / 3.0 + 5.0 * RADAU_S6},
    {13.0 / 3.0 - 7.0 * RADAU_S6 / 3.0, -23.0 / 3.0 + 22.0 * RADAU_S6 / 3.0, 10.0 / 3.0 - 5.0 * RADAU_S6},
    {1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0}};

#define RADAU_NEWTON_MAXITER 6      /* simplified Newton iterations per attempt */
#define RADAU_MIN_FACTOR 0.2        /* smallest step-size decrease after a rejection */
#define RADAU_MAX_FACTOR 10.0       /* largest step-size increase */
#define RADAU_KEEP_H_BELOW 1.2      /* keep h (and the LUs) when the factor is below this */
#define RADAU_JAC_RATE 1e-3         /* recompute J after a step whose Newton rate exceeded this */
#define RADAU_ERROR_ORDER 3         /* order of the embedded estimate: initial step, controller */
#define RADAU_FD_FLOOR 1e-5         /* finite differences: delta_j = sqrt(eps max(floor, |y_j|)) */
#define RADAU_EPS 2.220446049250313e-16
/* A Newton iteration that stops contracting with its increment below this (in units of the
 * error tolerance) has reached the rounding noise of f, and its iterate is kept. Measured on
 * the stiff spring (K = 1e6, atol/rtol = 1e-3): at rtol 1e-10 its velocity increments stall
 * at 1e-3..0.1 (an absolute noise of ~3e-14, eps K |x| h, against scales down to atol =
 * 1e-13), 50-5000 x newton_tol; taken for divergence, they halved h 3122 times in 3996 steps
 * (1208 at rtol 1e-9; scipy's Radau: 4561). With 0.1: 83 times in 2149 steps, and the
 * steps at rtol 1e-6 and 1e-9 unchanged; 0.3 already kept unconverged iterates at 1e-6. */
#define RADAU_NEWTON_NOISE 0.1
/* ... only where newton_tol is at most this (rtol <= 1e-8): at rtol 1e-4 (newton_tol 0.01) an
 * iterate stalled at 0.1 is slow convergence, not noise (kept, it changed the step counts). */
#define RADAU_NEWTON_NOISE_TOL 1e-4

typedef struct cdyn_radau {
    cdyn_ws_t *ws;
    double *J;                      /* ny x ny row-major */
    double *LUr; int *pivr;         /* LU of mu_real/h I - J */
    double complex *LUc; int *pivc; /* LU of (alpha + i beta)/h I - J */
    double complex *bc;
    double *Z, *W, *dW, *F, *Z0;    /* 3 x ny each */
    double *Zsol, *y_old;           /* the last accepted step's stages (dense output) */
    double *y_new, *f_new, *scale, *yt, *ZE, *err, *br, *fd;
    double t_old, h_abs_old, error_norm_old, newton_tol;
    int have_sol, have_old, lu_valid, current_jac, started;
    int fd_only;                    /* never use the analytic Jacobian (tests) */
    int ny;                         /* state size (2n + nw, or n + n - r (+ nw) for
                                     * constraint-velocity; the arrays have 2n + nw) */
    cdyn_band_t *band;              /* the banded Newton solve (uk_banded.c), or NULL */
} cdyn_radau_t;

void cdyn_radau_free(cdyn_radau_t *r)
{
    if (!r) return;
    ws_free(r->ws); free(r->J); free(r->LUr); free(r->pivr); free(r->LUc); free(r->pivc);
    free(r->bc); free(r->Z); free(r->W); free(r->dW); free(r->F); free(r->Z0); free(r->Zsol);
    free(r->y_old); free(r->y_new); free(r->f_new); free(r->scale); free(r->yt); free(r->ZE);
    free(r->err); free(r->br); free(r->fd);
    band_free(r->band);
    free(r);
}

static void lu_real_solve(int d, const double *LU, const int *piv, double *b);
static void lu_complex_solve(int d, const double complex *LU, const int *piv, double complex *b);

/* The dense Jacobian and LUs (ny x ny each), unless allocated: 0 or -1. */
static int radau_dense_alloc(cdyn_radau_t *r, const cdyn_model_t *md)
{
    if (r->J) return 0;
    const size_t d = sizeof(double), ny = CDYN_NY(md), nn = ny * ny;
    r->J = malloc(d * nn); r->LUr = malloc(d * nn); r->pivr = malloc(sizeof(int) * ny);
    r->LUc = malloc(sizeof(double complex) * nn); r->pivc = malloc(sizeof(int) * ny);
    return r->J && r->LUr && r->pivr && r->LUc && r->pivc ? 0 : -1;
}

/* (mu_real/h I - J)^-1 x and ((alpha + i beta)/h I - J)^-1 x by the current factors. */
static void radau_solve_real(cdyn_radau_t *r, double *x)
{
    if (r->band) band_solve_real(r->band, x);
    else lu_real_solve(r->ny, r->LUr, r->pivr, x);
}

static void radau_solve_complex(cdyn_radau_t *r, double complex *x)
{
    if (r->band) band_solve_complex(r->band, x);
    else lu_complex_solve(r->ny, r->LUc, r->pivc, x);
}

/* Persistent state of one integration (kept across the chunks of cdyn_radau5 calls). */
cdyn_radau_t *cdyn_radau_new(const cdyn_model_t *md)
{
    cdyn_radau_t *r = calloc(1, sizeof(cdyn_radau_t));
    if (!r) return NULL;
    const size_t d = sizeof(double), ny = CDYN_NY(md);
    int band_no_memory = 0;
    r->ws = ws_new(md);
    r->band = band_new(md, &band_no_memory);
    if (band_no_memory || (!r->band && radau_dense_alloc(r, md))) {
        cdyn_radau_free(r);
        return NULL;
    }
    r->bc = malloc(sizeof(double complex) * ny);
    r->Z = malloc(d * 3 * ny); r->W = malloc(d * 3 * ny); r->dW = malloc(d * 3 * ny);
    r->F = malloc(d * 3 * ny); r->Z0 = malloc(d * 3 * ny); r->Zsol = malloc(d * 3 * ny);
    r->y_old = malloc(d * ny); r->y_new = malloc(d * ny); r->f_new = malloc(d * ny);
    r->scale = malloc(d * ny); r->yt = malloc(d * ny); r->ZE = malloc(d * ny);
    r->err = malloc(d * ny); r->br = malloc(d * ny); r->fd = malloc(d * ny);
    if (!r->ws || !r->bc || !r->Z ||
        !r->W || !r->dW || !r->F || !r->Z0 || !r->Zsol || !r->y_old || !r->y_new ||
        !r->f_new || !r->scale || !r->yt || !r->ZE || !r->err || !r->br || !r->fd) {
        cdyn_radau_free(r);
        return NULL;
    }
    return r;
}

/* ---- dense LU with partial pivoting (row-major, in place) ------------------------------ */

/* P A = L U with whole rows swapped (LAPACK's getrf convention); 0, or -1 when a pivot is
 * exactly zero or not finite (the matrix is then unusable). */
static int lu_real(int d, double *A, int *piv)
{
    for (int k = 0; k < d; k++) {
        int p = k;
        double best = fabs(A[k * d + k]);
        for (int i = k + 1; i < d; i++)
            if (fabs(A[i * d + k]) > best) { best = fabs(A[i * d + k]); p = i; }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k)
            for (int j = 0; j < d; j++) { double s = A[k * d + j]; A[k * d + j] = A[p * d + j]; A[p * d + j] = s; }
        double inv = 1.0 / A[k * d + k];
        for (int i = k + 1; i < d; i++) {
            double l = A[i * d + k] * inv;
            A[i * d + k] = l;
            if (l != 0.0)
                for (int j = k + 1; j < d; j++) A[i * d + j] -= l * A[k * d + j];
        }
    }
    return 0;
}

static void lu_real_solve(int d, const double *LU, const int *piv, double *b)
{
    /* whole rows were swapped during the factorization (L included): P b first */
    for (int k = 0; k < d; k++)
        if (piv[k] != k) { double s = b[k]; b[k] = b[piv[k]]; b[piv[k]] = s; }
    for (int k = 0; k < d; k++)
        for (int i = k + 1; i < d; i++) b[i] -= LU[i * d + k] * b[k];
    for (int i = d - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < d; j++) s -= LU[i * d + j] * b[j];
        b[i] = s / LU[i * d + i];
    }
}

static int lu_complex(int d, double complex *A, int *piv)
{
    for (int k = 0; k < d; k++) {
        int p = k;
        double best = cabs(A[k * d + k]);
        for (int i = k + 1; i < d; i++)
            if (cabs(A[i * d + k]) > best) { best = cabs(A[i * d + k]); p = i; }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k)
            for (int j = 0; j < d; j++) { double complex s = A[k * d + j]; A[k * d + j] = A[p * d + j]; A[p * d + j] = s; }
        double complex inv = 1.0 / A[k * d + k];
        for (int i = k + 1; i < d; i++) {
            double complex l = A[i * d + k] * inv;
            A[i * d + k] = l;
            if (l != 0.0)
                for (int j = k + 1; j < d; j++) A[i * d + j] -= l * A[k * d + j];
        }
    }
    return 0;
}

static void lu_complex_solve(int d, const double complex *LU, const int *piv, double complex *b)
{
    /* whole rows were swapped during the factorization (L included): P b first */
    for (int k = 0; k < d; k++)
        if (piv[k] != k) { double complex s = b[k]; b[k] = b[piv[k]]; b[piv[k]] = s; }
    for (int k = 0; k < d; k++)
        for (int i = k + 1; i < d; i++) b[i] -= LU[i * d + k] * b[k];
    for (int i = d - 1; i >= 0; i--) {
        double complex s = b[i];
        for (int j = i + 1; j < d; j++) s -= LU[i * d + j] * b[j];
        b[i] = s / LU[i * d + i];
    }
}

/* ---- the Jacobian of f(t, y) = [q_dot; q_ddot] ------------------------------------------ */

/* Column-wise forward differences with Hairer's increments delta_j = sqrt(eps max(1e-5,
 * |y_j|)) (the representable difference (y_j + delta) - y_j is used). f holds f(t, y). */
static int radau_fd_jacobian(cdyn_radau_t *r, cdyn_run_t *run, const double *p, double t,
                             const double *y, const double *f, double *err_y)
{
    const int ny = r->ny;
    int st;
    if (r->band)
        return band_fd_jacobian(r->band, r->ws, run, p, t, y, f, r->yt, r->fd, err_y,
                                RADAU_EPS, RADAU_FD_FLOOR);
    memcpy(r->yt, y, sizeof(double) * ny);
    for (int j = 0; j < ny; j++) {
        double delta = sqrt(RADAU_EPS * fmax(RADAU_FD_FLOOR, fabs(y[j])));
        r->yt[j] = y[j] + delta;
        delta = r->yt[j] - y[j];
        if ((st = rhs(r->ws, run, t, r->yt, p, r->fd, err_y))) return st;
        for (int i = 0; i < ny; i++) r->J[i * ny + j] = (r->fd[i] - f[i]) / delta;
        r->yt[j] = y[j];
    }
    return 0;
}

/* An analytic Jacobian supplied by the caller: the Python driver's, assembled from the
 * sympy derivatives of M, Q, A, b (engine/dynamics.py acceleration_jacobian), which forms
 * no symbolic inverse of K. It returns 0 when it filled J (ny x ny, row-major)
 * with finite values; else finite differences are used at that state. Jacobians are
 * evaluated a few times per hundred steps, so the call back into Python costs little. */
typedef int (*cdyn_jacobian_fn)(double t, const double *y, double *J);
static cdyn_jacobian_fn radau_user_jacobian = 0;

void cdyn_set_jacobian_callback(cdyn_jacobian_fn fn) { radau_user_jacobian = fn; }

static int radau_jacobian(cdyn_radau_t *r, cdyn_run_t *run, const double *p, double t,
                          const double *y, const double *f, double *err_y)
{
    const int ny = r->ny;
    (void)ny;
    run->njev++;
    if (radau_user_jacobian && !r->fd_only) {
        if (radau_user_jacobian(t, y, r->J) == 0) return 0;
        run->n_jac_fallback++;  /* not finite (or not available) here */
        return radau_fd_jacobian(r, run, p, t, y, f, err_y);
    }
    /* Baumgarte's b has no symbolic J; projection integrates the standard equations */
    const cdyn_model_t *md = r->ws->md;
    if (md->acc_jac && (run->formulation == CDYN_FORMULATION_STANDARD
                        || run->formulation == CDYN_FORMULATION_PROJECTION)
            && !r->fd_only) {
        const int n = md->n;
        double Jbuf[2 * n * n];  /* d q_ddot/d q, then d q_ddot/d q_dot (n <= 8) */
        memset(Jbuf, 0, sizeof(Jbuf));
        md->acc_jac(t, y, y + n, p, Jbuf, Jbuf + n * n);
        int finite = 1;
        for (int i = 0; i < 2 * n * n; i++) finite &= isfinite(Jbuf[i]);
        if (finite) {
            memset(r->J, 0, sizeof(double) * ny * ny);
            for (int i = 0; i < n; i++) {
                r->J[i * ny + n + i] = 1.0;
                for (int j = 0; j < n; j++) {
                    r->J[(n + i) * ny + j] = Jbuf[i * n + j];
                    r->J[(n + i) * ny + n + j] = Jbuf[n * n + i * n + j];
                }
            }
            return 0;
        }
        run->n_jac_fallback++;  /* not finite here: finite differences instead */
    }
    return radau_fd_jacobian(r, run, p, t, y, f, err_y);
}

/* Factor both iteration matrices for step h; -1 when one is singular. */
static int radau_factor(cdyn_radau_t *r, cdyn_run_t *run, double h)
{
    const int ny = r->ny;
    const double mr = radau_mu_real / h;
    const double complex mc = (radau_mu_alpha - I * radau_mu_beta) / h;
    if (r->band) {
        run->nlu += 2;
        return band_factor(r->band, mr, mc);
    }
    for (int i = 0; i < ny * ny; i++) {
        r->LUr[i] = -r->J[i];
        r->LUc[i] = -r->J[i];
    }
    for (int i = 0; i < ny; i++) {
        r->LUr[i * ny + i] += mr;
        r->LUc[i * ny + i] += mc;
    }
    run->nlu += 2;
    if (lu_real(ny, r->LUr, r->pivr) || lu_complex(ny, r->LUc, r->pivc)) return -1;
    return 0;
}

/* Simplified Newton iteration for Z (scipy's solve_collocation_system). Returns 0 or an
 * ST_* code from an evaluation; *converged, *n_iter and *rate (-1: undefined) report it. */
static int radau_newton(cdyn_radau_t *r, cdyn_run_t *run, const double *p, double t,
                        const double *y, double h, int *converged, int *n_iter, double *rate,
                        double *err_y)
{
    const int ny = r->ny;
    const double mr = radau_mu_real / h;
    const double complex mc = (radau_mu_alpha - I * radau_mu_beta) / h;
    const double tol = r->newton_tol;
    double dW_norm_old = -1.0, rate_old = -1.0;
    int st, k;
    *converged = 0;
    *rate = -1.0;
    memcpy(r->Z, r->Z0, sizeof(double) * 3 * ny);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < ny; j++)
            r->W[i * ny + j] = radau_TI[i][0] * r->Z0[j] + radau_TI[i][1] * r->Z0[ny + j]
                               + radau_TI[i][2] * r->Z0[2 * ny + j];
    for (k = 0; k < RADAU_NEWTON_MAXITER; k++) {
        int finite = 1;
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < ny; j++) r->yt[j] = y[j] + r->Z[i * ny + j];
            if ((st = rhs(r->ws, run, t + radau_c[i] * h, r->yt, p, r->F + i * ny, err_y)))
                return st;
        }
        for (int j = 0; j < 3 * ny; j++) finite &= isfinite(r->F[j]);
        if (!finite) break;
        for (int j = 0; j < ny; j++) {
            double f0 = r->F[j], f1 = r->F[ny + j], f2 = r->F[2 * ny + j];
            r->br[j] = radau_TI[0][0] * f0 + radau_TI[0][1] * f1 + radau_TI[0][2] * f2
                       - mr * r->W[j];
            double re = radau_TI[1][0] * f0 + radau_TI[1][1] * f1 + radau_TI[1][2] * f2;
            double im = radau_TI[2][0] * f0 + radau_TI[2][1] * f1 + radau_TI[2][2] * f2;
            r->bc[j] = (re + I * im) - mc * (r->W[ny + j] + I * r->W[2 * ny + j]);
        }
        radau_solve_real(r, r->br);
        radau_solve_complex(r, r->bc);
        double s2 = 0.0;
        for (int j = 0; j < ny; j++) {
            r->dW[j] = r->br[j];
            r->dW[ny + j] = creal(r->bc[j]);
            r->dW[2 * ny + j] = cimag(r->bc[j]);
            for (int i = 0; i < 3; i++) {
                double v = r->dW[i * ny + j] / r->scale[j];
                s2 += v * v;
            }
        }
        double dW_norm = sqrt(s2) / sqrt(3.0 * ny);
        if (dW_norm_old >= 0.0) *rate = dW_norm / dW_norm_old;
        /* diverging, or too slow to reach tol within the remaining iterations; at the
         * rounding level of f (RADAU_NEWTON_NOISE) the last iterate is kept, with the
         * rate before the stall (noise says nothing about J) */
        if (*rate >= 0.0 && (*rate >= 1.0 ||
                pow(*rate, RADAU_NEWTON_MAXITER - k) / (1.0 - *rate) * dW_norm > tol)) {
            if (dW_norm <= RADAU_NEWTON_NOISE && tol <= RADAU_NEWTON_NOISE_TOL) {
                *converged = 1;
                *rate = rate_old;
            }
            break;
        }
        for (int j = 0; j < 3 * ny; j++) r->W[j] += r->dW[j];
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < ny; j++)
                r->Z[i * ny + j] = radau_T[i][0] * r->W[j] + radau_T[i][1] * r->W[ny + j]
                                   + radau_T[i][2] * r->W[2 * ny + j];
        if (dW_norm == 0.0 || (*rate >= 0.0 && *rate / (1.0 - *rate) * dW_norm < tol)) {
            *converged = 1;
            break;
        }
        dW_norm_old = dW_norm;
        rate_old = *rate;
    }
    *n_iter = (k < RADAU_NEWTON_MAXITER ? k : RADAU_NEWTON_MAXITER - 1) + 1;
    return 0;
}

/* Gustafsson's predictive controller (Hairer-Wanner IV (8.25)); have_old = 0: one-step. */
static double radau_predict_factor(double h_abs, double h_abs_old, double err, double err_old,
                                   int have_old)
{
    double multiplier = 1.0;
    if (have_old && err != 0.0)
        multiplier = h_abs / h_abs_old * pow(err_old / err, 1.0 / (RADAU_ERROR_ORDER + 1));
    if (err == 0.0) return INFINITY;
    return fmin(1.0, multiplier) * pow(err, -1.0 / (RADAU_ERROR_ORDER + 1));
}

/* The collocation polynomial of the accepted step from t (size h, stages Z) at ts, into ys
 * (sample_fn of take_samples). */
typedef struct {
    const cdyn_radau_t *r;
    const double *y;
    double t, h;
} radau_sample_t;

static int radau_sample(void *step, double ts, double *ys)
{
    const radau_sample_t *s = step;
    const int ny = s->r->ny;
    const double *Z = s->r->Z, *y = s->y;
    double x = (ts - s->t) / s->h;
    for (int j = 0; j < ny; j++) {
        double q0 = 0.0, q1 = 0.0, q2 = 0.0;
        for (int k = 0; k < 3; k++) {
            double z = Z[k * ny + j];
            q0 += z * radau_P[k][0]; q1 += z * radau_P[k][1]; q2 += z * radau_P[k][2];
        }
        ys[j] = y[j] + q0 * x + q1 * x * x + q2 * x * x * x;
    }
    return 0;
}

/* Radau IIA from run->t to run->t1; the interface of cdyn_dop853 (chunks, samples, step
 * log, status codes), its persistent state in args->memory (cdyn_radau_new). */
int cdyn_radau5(const cdyn_model_t *md, cdyn_run_t *run, const cdyn_radau5_args_t *args)
{
    cdyn_radau_t *r = args->memory;
    const cdyn_explicit_args_t *io = &args->arrays;
    double *y = io->y, *f = io->f, *err_y = io->err_y;
    const double *p = io->p;
    const int ny_full = CDYN_NY(md);
    int st = 0;
    double t = run->t;
    const double t1 = run->t1, rtol = run->rtol;
    const double clock_started = cdyn_clock();
    cdyn_timer_t timer = timer_start(clock_started);
    const int cv = run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY;
    const int projecting = run->formulation == CDYN_FORMULATION_PROJECTION;
    if (!r->started) r->ny = cv ? run->ny : ny_full;
    const int ny = r->ny;
    if (cv && cv_load(r->ws, io->cv_index, io->cv_qd_dep)) return ST_NO_MEMORY;
    /* the spec's events (NULL without: none of their code runs) */
    events_t *ev = events_new(r->ws, run, io, ny, &st);
    if (st) return st;

    if (!r->started) {
        /* the banded solve needs the model's own Jacobian of [q_dot; q_ddot]: not a
         * caller's dense one, nor constraint-velocity's state */
        if (r->band && (radau_user_jacobian || r->fd_only || cv || ny != ny_full)) {
            band_free(r->band);
            r->band = NULL;
            if (radau_dense_alloc(r, md)) { st = ST_NO_MEMORY; goto out; }
        }
        run->newton_banded = r->band != NULL;
        run->newton_bandwidth = r->band ? r->band->hb : 0;
        if ((st = rhs(r->ws, run, t, y, p, f, err_y))) goto out;
        run->have_f = 1;
        r->newton_tol = fmax(10.0 * RADAU_EPS / rtol, fmin(0.03, sqrt(rtol)));
        if (run->h_abs <= 0.0 &&      /* scipy's select_initial_step (order 3) */
                (st = initial_step(r->ws, run, ny, t, y, f, p, RADAU_ERROR_ORDER, r->f_new,
                                   r->yt, r->scale, err_y)))
            goto out;
        if ((st = radau_jacobian(r, run, p, t, y, f, err_y))) goto out;
        r->current_jac = 1;
        r->lu_valid = 0;
        r->have_sol = 0;
        r->have_old = 0;
        r->started = 1;
    }
    events_start(ev, t, y);

    while (t < t1) {
        if (run->n_steps >= run->chunk_end || run->n_steps >= run->max_steps ||
            CDYN_WINDOW_HALF_FULL(run) || events_buffer_low(ev) ||
            timer_expired(run, &timer)) {
            st = ST_PAUSE;
            goto out;
        }
        double min_step = 10.0 * fabs(nextafter(t, INFINITY) - t);
        double h_abs = run->h_abs, h_abs_old = r->h_abs_old, err_old = r->error_norm_old;
        int have_old = r->have_old;
        if (h_abs < min_step) { h_abs = min_step; have_old = 0; }
        double h = 0.0, t_new = t, error_norm = 0.0, rate = -1.0, safety = 0.0;
        int rejected = 0, accepted = 0, n_iter = 0;
        while (!accepted) {
            if (h_abs < min_step) { st = ST_TOO_SMALL; goto out; }
            t_new = attempt_end(t, t1, &h_abs, &h);
            /* starting guess: the previous step's collocation polynomial, extrapolated */
            if (!r->have_sol) {
                memset(r->Z0, 0, sizeof(double) * 3 * ny);
            } else {
                double hp = t - r->t_old;
                for (int i = 0; i < 3; i++) {
                    double x = (t + h * radau_c[i] - r->t_old) / hp;
                    double x1 = x, x2 = x * x, x3 = x * x * x;
                    for (int j = 0; j < ny; j++) {
                        double q0 = 0.0, q1 = 0.0, q2 = 0.0;
                        for (int s = 0; s < 3; s++) {
                            double z = r->Zsol[s * ny + j];
                            q0 += z * radau_P[s][0]; q1 += z * radau_P[s][1]; q2 += z * radau_P[s][2];
                        }
                        r->Z0[i * ny + j] = r->y_old[j] + q0 * x1 + q1 * x2 + q2 * x3 - y[j];
                    }
                }
            }
            for (int i = 0; i < ny; i++) r->scale[i] = CDYN_ATOL(run, i) + fabs(y[i]) * rtol;
            int converged = 0, singular = 0;
            while (!converged) {
                if (!r->lu_valid) {
                    if (radau_factor(r, run, h)) { singular = 1; r->lu_valid = 0; break; }
                    r->lu_valid = 1;
                }
                if ((st = radau_newton(r, run, p, t, y, h, &converged, &n_iter, &rate, err_y)))
                    goto out;
                if (!converged) {
                    if (r->current_jac) break;
                    if ((st = radau_jacobian(r, run, p, t, y, f, err_y))) goto out;
                    r->current_jac = 1;
                    r->lu_valid = 0;
                }
            }
            if (singular || !converged) {   /* halve the step, refactor */
                h_abs *= 0.5;
                r->lu_valid = 0;
                continue;
            }
            for (int j = 0; j < ny; j++) {
                r->y_new[j] = y[j] + r->Z[2 * ny + j];
                r->ZE[j] = (r->Z[j] * radau_e[0] + r->Z[ny + j] * radau_e[1]
                            + r->Z[2 * ny + j] * radau_e[2]) / h;
                r->err[j] = f[j] + r->ZE[j];
            }
            radau_solve_real(r, r->err);
            for (int j = 0; j < ny; j++) {
                r->scale[j] = CDYN_ATOL(run, j) + fmax(fabs(y[j]), fabs(r->y_new[j])) * rtol;
                r->yt[j] = r->err[j] / r->scale[j];
            }
            error_norm = rms(r->yt, ny);
            safety = 0.9 * (2 * RADAU_NEWTON_MAXITER + 1) / (2 * RADAU_NEWTON_MAXITER + n_iter);
            if (rejected && error_norm > 1.0) {   /* improved estimate (Hairer-Wanner 8.20) */
                for (int j = 0; j < ny; j++) r->yt[j] = y[j] + r->err[j];
                if ((st = rhs(r->ws, run, t, r->yt, p, r->fd, err_y))) goto out;
                for (int j = 0; j < ny; j++) r->err[j] = r->fd[j] + r->ZE[j];
                radau_solve_real(r, r->err);
                for (int j = 0; j < ny; j++) r->yt[j] = r->err[j] / r->scale[j];
                error_norm = rms(r->yt, ny);
            }
            if (error_norm > 1.0) {
                double factor = radau_predict_factor(h_abs, h_abs_old, error_norm, err_old, have_old);
                h_abs *= fmax(RADAU_MIN_FACTOR, safety * factor);
                r->lu_valid = 0;
                rejected = 1;
            } else {
                accepted = 1;
            }
        }
        int recompute_jac = n_iter > 2 && rate > RADAU_JAC_RATE;
        double factor = radau_predict_factor(h_abs, h_abs_old, error_norm, err_old, have_old);
        factor = fmin(RADAU_MAX_FACTOR, safety * factor);
        if (!recompute_jac && factor < RADAU_KEEP_H_BELOW) factor = 1.0;
        else r->lu_valid = 0;

        if ((st = step_accepted(run, t, t_new, r->y_new, ny, io->step_t, io->step_h,
                                err_y)))
            goto out;
        radau_sample_t sample = {.r = r, .y = y, .t = t, .h = h};
        if (ev) {  /* on the step's end before its projection (as the explicit drivers) */
            double t_stop = t_new;
            st = events_step(ev, t, t_new, r->y_new, radau_sample, &sample, &t_stop);
            if (st == ST_EVENT_STOP) {  /* the run ends at the event: samples up to it */
                int sst = take_samples(r->ws, run, p, io->sample_t, io->samples, err_y, ny,
                                       t_stop, ev->y_stop, r->err, radau_sample, &sample);
                if (sst) { st = sst; goto out; }
                t = t_stop;
                memcpy(y, ev->y_stop, sizeof(double) * ny);
                run->t = t;
                goto out;
            }
            if (st) goto out;
        }
        /* projection: the step's end onto the manifold before f is evaluated there (the
         * collocation polynomial below still interpolates from y; its samples are
         * projected too) */
        if (projecting && (st = project_state(r->ws, run, t_new, r->y_new, p))) {
            run->err_t = t_new;
            memcpy(err_y, r->y_new, sizeof(double) * ny);
            goto out;
        }
        if ((st = rhs(r->ws, run, t_new, r->y_new, p, r->f_new, err_y))) goto out;
        if ((st = rank_accepted(r->ws, run, t_new, r->y_new, p, err_y))) goto out;
        /* samples from the collocation polynomial of this step (constraint-velocity: its
         * state first, in r->err, free here, then [q, q_dot]) */
        if ((st = take_samples(r->ws, run, p, io->sample_t, io->samples, err_y, ny, t_new,
                               r->y_new, r->err, radau_sample, &sample)))
            goto out;
        if (recompute_jac) {
            if ((st = radau_jacobian(r, run, p, t_new, r->y_new, r->f_new, err_y))) goto out;
            r->current_jac = 1;
        } else {
            r->current_jac = 0;
        }
        /* as scipy: the "old" step size is the one proposed at the start of this step */
        r->h_abs_old = run->h_abs;
        r->error_norm_old = error_norm;
        r->have_old = 1;
        run->h_abs = h_abs * factor;
        memcpy(r->y_old, y, sizeof(double) * ny);
        memcpy(r->Zsol, r->Z, sizeof(double) * 3 * ny);
        r->t_old = t;
        r->have_sol = 1;
        t = t_new;
        memcpy(y, r->y_new, sizeof(double) * ny);
        memcpy(f, r->f_new, sizeof(double) * ny);
        run->t = t;
        /* the dependent set may have degraded: the caller decides (a new solver, as the
         * Python driver's, with the last h) */
        if (cv && t < t1 && (st = cv_repartition(r->ws, run, t, y, p, err_y, h))) goto out;
    }
    st = ST_DONE;
out:
    driver_end(run, r->ws, t, clock_started, io->cv_qd_dep);
    events_free(ev);
    return st;
}

/* The Jacobian Radau uses at (t, y), for tests: analytic (where generated and finite) when
 * analytic != 0, else finite differences. J is ny x ny row-major; 0 or an ST_* code. */
int cdyn_jacobian(const cdyn_model_t *md, cdyn_run_t *run, const double *p, double t,
                  const double *y, int analytic, double *J, double *err_y)
{
    const int ny_full = CDYN_NY(md);
    cdyn_radau_t *r = cdyn_radau_new(md);
    if (!r) return ST_NO_MEMORY;
    band_free(r->band);  /* the dense Jacobian, whatever the model's band */
    r->band = NULL;
    if (radau_dense_alloc(r, md)) { cdyn_radau_free(r); return ST_NO_MEMORY; }
    int st = rhs(r->ws, run, t, y, p, r->f_new, err_y);
    r->fd_only = !analytic;
    r->ny = ny_full;
    if (!st) st = radau_jacobian(r, run, p, t, y, r->f_new, err_y);
    if (!st) memcpy(J, r->J, sizeof(double) * ny_full * ny_full);
    cdyn_radau_free(r);
    return st;
}

/* Solve A x = b in place with the LU above (for tests of the factorization): 0 or -1. */
int cdyn_lu_solve_test(int d, double *A, double *b, int complex_too)
{
    int *piv = malloc(sizeof(int) * d);
    double complex *Ac = malloc(sizeof(double complex) * d * d), *bc = malloc(sizeof(double complex) * d);
    int st = -1;
    if (piv && Ac && bc) {
        for (int i = 0; i < d * d; i++) Ac[i] = A[i] * (1.0 + 0.5 * I);
        for (int i = 0; i < d; i++) bc[i] = b[i] * (1.0 + 0.5 * I);
        st = lu_real(d, A, piv);
        if (!st) lu_real_solve(d, A, piv, b);
        if (!st && complex_too) {   /* (1 + i/2) A x = (1 + i/2) b has the same real x */
            st = lu_complex(d, Ac, piv);
            if (!st) {
                lu_complex_solve(d, Ac, piv, bc);
                for (int i = 0; i < d; i++)
                    if (!(cabs(bc[i] - b[i]) <= 1e-8 * (1.0 + fabs(b[i])))) st = -2;
            }
        }
    }
    free(piv); free(Ac); free(bc);
    return st;
}

/* The banded finite-difference Jacobian at (t, y), for tests: written out into J (ny x ny
 * row-major, the state's order, zero outside the band); 1 when the model has no usable
 * band (J untouched), else 0 or an ST_* code. */
int cdyn_band_jacobian_test(const cdyn_model_t *md, cdyn_run_t *run, const double *p,
                            double t, const double *y, double *J, double *err_y)
{
    cdyn_radau_t *r = cdyn_radau_new(md);
    if (!r) return ST_NO_MEMORY;
    int st = 1;
    if (r->band) {
        cdyn_band_t *b = r->band;
        r->ny = CDYN_NY(md);
        st = rhs(r->ws, run, t, y, p, r->f_new, err_y);
        if (!st) st = radau_fd_jacobian(r, run, p, t, y, r->f_new, err_y);
        if (!st) {   /* [[0, I], [Jq, Jv]] */
            const int n = b->n, ny = 2 * b->n;
            memset(J, 0, sizeof(double) * ny * ny);
            for (int i = 0; i < n; i++) {
                J[i * ny + n + i] = 1.0;
                for (int j = i - b->hb; j <= i + b->hb; j++)
                    if (j >= 0 && j < n) {
                        J[(n + i) * ny + j] = b->Jq[i * b->wj + (j - i + b->hb)];
                        J[(n + i) * ny + n + j] = b->Jv[i * b->wj + (j - i + b->hb)];
                    }
            }
        }
    }
    cdyn_radau_free(r);
    return st;
}
