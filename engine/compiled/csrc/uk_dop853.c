/* cdyn compiled backend: the Udwadia-Kalaba acceleration (Eq. 5) and scipy's DOP853.
 *
 * Part of the drivers library (cdyn_drivers.c includes this file first, after the DOP853
 * tables): compiled once, for every model. The model comes in at run time as its
 * descriptor (cdyn_model.h): the sizes n, m, h, np, ninv, the mass kind (0 identity,
 * 1 diagonal, 2 dense), nw (1 when the energy balance is kept: the state ends with the
 * work W), the structural nonzeros of A (nz_row/nz_col, column by column; k_first: the
 * first structural nonzero column of each row of A M^-1 A^T; A packed, nonzero e at
 * A[a_slot[e]], when a_packed) and the model's functions
 * terms, constraints, invariants, energy_terms (out = [E, w0],
 * dW/dt = w0 + (M q_dot) . q_ddot), position_jac, velocity_jac and acc_jac (or NULL).
 * Every output entry that is structurally zero is never written: work arrays start zeroed.
 *
 * The numerics mirror engine/dynamics.py (Cholesky of M, Cholesky of the Gram matrix
 * K = A M^-1 A^T trusted when (min diag / max diag)^2 > 1e-10, else the minimum-norm
 * least-squares solution by SVD with relative cut-off 1e-10) and scipy's DOP853
 * (scipy/integrate/_ivp/rk.py: the same step-size control, error norm, initial step and
 * dense output), so that the two backends agree to rounding on the same step sequence.
 */

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* The size of y = [q, q_dot], then W when the energy balance is kept (it feeds nothing
 * back; projections and the constraint-velocity partition leave it alone). */
#define CDYN_NY(md) (2 * (md)->n + (md)->nw + (md)->ns)
/* ... and with forward sensitivities S / sigma after them (ns = 2 n k entries, uk_sens.c). */
/* The absolute tolerance of state entry i: run->atol_y[i] when the run has one per entry
 * (simulate.atol given per coordinate), else run->atol for every entry. */
#define CDYN_ATOL(run, i) ((run)->atol_y ? (run)->atol_y[i] : (run)->atol)
#define N_STAGES 12
#define N_STAGES_EXTENDED 16
#define INTERPOLATOR_POWER 7
#define SAFETY 0.9
#define MIN_FACTOR 0.2
#define MAX_FACTOR 10.0
#define ERROR_EXPONENT (-1.0 / 8.0)
#define GRAM_MIN_RECIPROCAL_CONDITION 1e-10
#define RANK_RCOND 1e-10
#define JACOBI_MAX_SWEEPS 80
/* engine/numeric/mass_check.py's MASS_MIN_RECIPROCAL_CONDITION: M is numerically singular
 * when (min pivot / max pivot)^2 of its Cholesky factor, about 1/cond(M), is below it. */
#define MASS_MIN_RECIPROCAL_CONDITION 1e-10

/* The run struct, the argument structs, the status codes ST_* and the formulation codes
 * CDYN_FORMULATION_*: the generated header (engine/contract/abi.py). */
#include "cdyn_abi.h"

/* A streamed run (Python's sink) reuses a window of sample rows: pause (ST_PAUSE) before a
 * step once the window is half full, so that Python empties it and no step can run past
 * its end unless one step alone covers half a window of sample times. */
static int cdyn_stream_pause = 0;

void cdyn_set_stream_pause(int on) { cdyn_stream_pause = on; }

#define CDYN_WINDOW_HALF_FULL(run) \
    (cdyn_stream_pause && (run)->n_samples > 0 && 2 * (run)->next_sample >= (run)->n_samples)

/* cdyn_run_t: one integration's settings, position and counters (cdyn_abi.h). */

/* Monotonic seconds: run->step_s adds up the time from a driver call's first evaluation
 * to its return, so that the work-precision study can tell the stepping from the fixed
 * per-run cost around it (allocation, Python, samples' storage, audits). */
static double cdyn_clock(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

/* A driver call's wall-clock budget (run->chunk_s): Python honours signals and
 * max_wall_time only between calls, so a call must return after about chunk_s whatever a
 * step costs (a fixed step count would take minutes at large n). The clock is read every
 * `every` steps, `every` adapted so that a read falls about every chunk_s / 10: a few
 * hundred nanoseconds per read are then invisible however cheap a step is. */
typedef struct {
    double started, last;   /* cdyn_clock() at the call's start, at the last read */
    long every, countdown;  /* steps between reads, steps until the next read */
} cdyn_timer_t;

/* Reads per chunk_s (the adaptation's target cadence). */
#define TIMER_READS_PER_CHUNK 10.0
/* Bounds of the steps between clock reads. */
#define TIMER_MAX_EVERY 100000L

static cdyn_timer_t timer_start(double started)
{
    /* the first read after the first step: every call makes progress */
    cdyn_timer_t tm = {started, started, 1, 2};
    return tm;
}

/* 1 when the call has run for run->chunk_s (checked before each step; 0 without a
 * budget). */
static int timer_expired(const cdyn_run_t *run, cdyn_timer_t *tm)
{
    if (!(run->chunk_s > 0.0) || --tm->countdown > 0) return 0;
    const double now = cdyn_clock(), target = run->chunk_s / TIMER_READS_PER_CHUNK;
    const double since = now - tm->last;
    if (since < 0.5 * target && tm->every < TIMER_MAX_EVERY) tm->every *= 2;
    else if (since > 2.0 * target && tm->every > 1) tm->every /= 2;
    tm->countdown = tm->every;
    tm->last = now;
    return now - tm->started >= run->chunk_s;
}

/* The work arrays of one evaluation, sized by the model (ws_new: one zeroed block), and
 * the dense buffers only a fallback path or one formulation needs, allocated (zeroed) at
 * their first use and freed by ws_free. With M identity or diagonal the block is O(n + m
 * + nnz + envelope of K): A is packed (md->a_packed) and K = A M^-1 A^T is stored on its
 * envelope only, row i from k_first[i] to i at K[kb[i] + k] (a skyline); at N = 3000 of
 * the chain (n = 6000, m = 3000) the dense layout reserved ~720 MB per workspace. */
typedef struct {
    const cdyn_model_t *md;
    double *M;             /* n*n (mass 2) or n */
    double *Q, *a, *c, *yv, *sq;                    /* n */
    double *A;             /* packed (a_size) when md->a_packed, else m*n row-major */
    const int *ai;         /* A's nonzero e at A[ai[e]] (md->a_slot, or i * n + j dense) */
    double *b, *r, *w, *phi, *g;                    /* m, m, m, h, m */
    double *K;             /* the envelope of K (k_size; mass 0, 1) or m*m (mass 2) */
    long *kb;              /* K's row bases: entry (i, k) at K[kb[i] + k] (m) */
    double *L;             /* n*n (mass 2) */
    double *Z;             /* L^-1 A^T, n*m (mass 2) */
    /* allocated at first use (ws_lazy): */
    double *G, *V;         /* SVD work: n*m, m*m (the SVD fallbacks, constraint-velocity) */
    double *Ad;            /* the packed A scattered dense, m*n (ws_dense_A) */
    double *Kd;            /* the projection's dense Gram matrix, m*m (mass 0, 1) */
    double rank_margin;    /* dependent constraints: sigma_r0 / scale at the last evaluation */
    /* A M^-1 A^T solves by path since the last ws_flush_counts (run->n_*_solves) */
    long n_envelope, n_dense, n_svd;
    int proj_factored;     /* projection: K holds the envelope factor of this projection */
    int proj_rows;         /* ... and its rows factored (m when positive definite) */
    /* constraint-velocity: dependent / independent velocity indices, the last dependent
     * velocities (the Newton start, as the Python formulation keeps them) */
    int n_dep, *dep, *ind;                          /* n, n */
    double *qd_dep, *qv, *qdd, *step;               /* n */
    double *Jv, *gv, *JD;  /* m*n, m, m*m: allocated by cv_load (that formulation only) */
    int *piv;                                       /* m */
} cdyn_ws_t;

/* The next `count` entries (at least one) of a block being carved into arrays. */
static double *ws_doubles(double **cursor, size_t count)
{
    double *p = *cursor;
    *cursor += count > 0 ? count : 1;
    return p;
}

static int *ws_ints(int **cursor, size_t count)
{
    int *p = *cursor;
    *cursor += count > 0 ? count : 1;
    return p;
}

/* The entries of K's envelope (rows from k_first[i] to i). */
static size_t ws_envelope_size(const cdyn_model_t *md)
{
    size_t size = 0;
    for (int i = 0; i < md->m; i++) size += (size_t)(i - md->k_first[i] + 1);
    return size;
}

/* The bytes of model md's workspace block (ws_new's one allocation; the buffers of
 * ws_lazy come on top only on the paths that need them). */
static size_t ws_block_bytes(const cdyn_model_t *md)
{
    const size_t n = md->n, m = md->m, h = md->h, dense = md->mass == 2;
    const size_t a = md->a_packed ? (size_t)md->a_size : m * n;
    const size_t k = dense ? m * m : ws_envelope_size(md);
    const size_t doubles = (dense ? n * n : n) + 5 * n + a + 4 * m + h + k
        + (dense ? n * n : 0) + (dense ? n * m : 0) + 4 * n + m + 32;  /* + one per empty */
    const size_t ints = 2 * n + m + (md->a_packed ? 0 : (size_t)md->nnz) + 8;
    return sizeof(cdyn_ws_t) + sizeof(double) * doubles + sizeof(long) * (m + 1)
        + sizeof(int) * ints;
}

/* A zeroed workspace for model md (one allocation and the lazy buffers: ws_free releases
 * them), or NULL. */
static cdyn_ws_t *ws_new(const cdyn_model_t *md)
{
    const size_t n = md->n, m = md->m, h = md->h, dense = md->mass == 2;
    cdyn_ws_t *ws = calloc(1, ws_block_bytes(md));
    if (!ws) return NULL;
    long *kb = (long *)(ws + 1);
    ws->kb = kb;
    double *d = (double *)(kb + m + 1);
    ws->md = md;
    ws->M = ws_doubles(&d, dense ? n * n : n);
    ws->Q = ws_doubles(&d, n); ws->a = ws_doubles(&d, n); ws->c = ws_doubles(&d, n);
    ws->yv = ws_doubles(&d, n); ws->sq = ws_doubles(&d, n);
    ws->A = ws_doubles(&d, md->a_packed ? (size_t)md->a_size : m * n);
    ws->b = ws_doubles(&d, m); ws->r = ws_doubles(&d, m);
    ws->w = ws_doubles(&d, m); ws->phi = ws_doubles(&d, h); ws->g = ws_doubles(&d, m);
    if (dense) {
        ws->K = ws_doubles(&d, m * m);
        for (size_t i = 0; i < m; i++) kb[i] = (long)(i * m);
    } else {
        long offset = 0;
        for (size_t i = 0; i < m; i++) {
            kb[i] = offset - md->k_first[i];
            offset += (long)i - md->k_first[i] + 1;
        }
        ws->K = ws_doubles(&d, (size_t)offset);
    }
    ws->L = ws_doubles(&d, dense ? n * n : 0);
    ws->Z = ws_doubles(&d, dense ? n * m : 0);
    ws->qd_dep = ws_doubles(&d, n); ws->qv = ws_doubles(&d, n);
    ws->qdd = ws_doubles(&d, n); ws->step = ws_doubles(&d, n);
    ws->gv = ws_doubles(&d, m);
    int *k = (int *)d;
    ws->dep = ws_ints(&k, n); ws->ind = ws_ints(&k, n); ws->piv = ws_ints(&k, m);
    if (md->a_packed) {
        ws->ai = md->a_slot;
    } else {
        int *ai = ws_ints(&k, md->nnz);
        for (int e = 0; e < md->nnz; e++) ai[e] = md->nz_row[e] * md->n + md->nz_col[e];
        ws->ai = ai;
    }
    return ws;
}

/* A buffer of ws allocated zeroed at its first use (count doubles, at least one); NULL
 * when out of memory. */
static double *ws_lazy(double **buffer, size_t count)
{
    if (!*buffer) *buffer = calloc(count > 0 ? count : 1, sizeof(double));
    return *buffer;
}

/* The SVD work G (n*m), V (m*m) of a fallback path; 0 or ST_NO_MEMORY. */
static int ws_svd_buffers(cdyn_ws_t *ws)
{
    const size_t n = ws->md->n, m = ws->md->m;
    return ws_lazy(&ws->G, n * m) && ws_lazy(&ws->V, m * m) ? 0 : ST_NO_MEMORY;
}

/* A as m x n row-major: ws->A itself when it is dense, else the packed A scattered into
 * ws->Ad (the entries off A's pattern stay the zeros of its allocation, so the result is
 * the dense A terms would have written). NULL when out of memory. */
static const double *ws_dense_A(cdyn_ws_t *ws)
{
    const cdyn_model_t *md = ws->md;
    if (!md->a_packed) return ws->A;
    if (!ws_lazy(&ws->Ad, (size_t)md->m * md->n)) return NULL;
    for (int e = 0; e < md->nnz; e++)
        ws->Ad[md->nz_row[e] * md->n + md->nz_col[e]] = ws->A[ws->ai[e]];
    return ws->Ad;
}

static void ws_free(cdyn_ws_t *ws)
{
    if (!ws) return;
    free(ws->G); free(ws->V); free(ws->Ad); free(ws->Kd);
    free(ws->Jv); free(ws->JD);
    free(ws);
}

/* The solves' path counts of ws added to the run's (ws may be NULL). */
static void ws_flush_counts(cdyn_ws_t *ws, cdyn_run_t *run)
{
    if (!ws) return;
    run->n_envelope_solves += ws->n_envelope;
    run->n_dense_solves += ws->n_dense;
    run->n_svd_solves += ws->n_svd;
    ws->n_envelope = ws->n_dense = ws->n_svd = 0;
}

/* Defined in uk_cvel.c (included after this file and uk_radau5.c). */
static int cv_rhs(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y, const double *p,
                  double *f, double *err_y);
static int cv_full_state(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                         const double *p, double *out);
static int cv_needs_restart(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                            const double *p, double *out);
static int cv_load(cdyn_ws_t *ws, const int *cv_index, const double *cv_qd_dep);
/* Defined in uk_project.c: the projection formulation's correction. */
static int project_state(cdyn_ws_t *ws, cdyn_run_t *run, double t, double *y, const double *p);
/* Defined in uk_sens.c: the sensitivities' rate after f's first 2n + nw entries, and
 * their projection after project_state's. */
static int sens_rate(cdyn_ws_t *ws, const cdyn_run_t *run, double t, const double *y,
                     const double *p, double *f);
static int sens_project(cdyn_ws_t *ws, double t, double *y, const double *p);
/* Defined in uk_rank.c (included after this file): the rank-calibrated solve. */
static int rank_pinv_solve(const cdyn_run_t *run, int n, int m, double *G, double *V,
                           const double *r, double *y, double *margin);
static int rank_accepted(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y,
                         const double *p, double *err_y);

/* ---- linear algebra ------------------------------------------------------------------ */

/* Cholesky of a dense SPD matrix S (d x d, row-major) into lower L (in place allowed when
 * S == L); envelope_cholesky below is the same arithmetic on K's envelope storage. */
static int cholesky(int d, const double *S, double *L)
{
    for (int i = 0; i < d; i++) {
        for (int k = 0; k <= i; k++) {
            double s = S[i * d + k];
            for (int j = 0; j < k; j++) s -= L[i * d + j] * L[k * d + j];
            if (k == i) {
                if (!(s > 0.0)) return -1;   /* not positive definite (or NaN) */
                L[i * d + i] = sqrt(s);
            } else {
                L[i * d + k] = s / L[k * d + k];
            }
        }
    }
    return 0;
}

/* Solve L z = r then L^T w = z, w may alias r. */
static void cho_solve(int d, const double *L, const double *r, double *w)
{
    if (w != r) memcpy(w, r, sizeof(double) * d);
    for (int i = 0; i < d; i++) {
        double s = w[i];
        for (int j = 0; j < i; j++) s -= L[i * d + j] * w[j];
        w[i] = s / L[i * d + i];
    }
    for (int i = d - 1; i >= 0; i--) {
        w[i] /= L[i * d + i];
        for (int j = 0; j < i; j++) w[j] -= L[i * d + j] * w[i];
    }
}

/* The envelope Cholesky of K = A M^-1 A^T in place, K stored on its envelope only (row
 * i from first[i] to i, entry (i, k) at K[kb[i] + k]): the arithmetic of cholesky()
 * restricted to the envelope (entries from first[i] on), in the same order. */
static int envelope_cholesky(int d, double *K, const long *kb, const int *first)
{
    for (int i = 0; i < d; i++) {
        const int fi = first[i];
        double *Ki = K + kb[i];
        for (int k = fi; k <= i; k++) {
            const int fk = first[k], j0 = fi > fk ? fi : fk;
            const double *Kk = K + kb[k];
            double s = Ki[k];
            for (int j = j0; j < k; j++) s -= Ki[j] * Kk[j];
            if (k == i) {
                if (!(s > 0.0)) return -1;   /* not positive definite (or NaN) */
                Ki[i] = sqrt(s);
            } else {
                Ki[k] = s / Kk[k];
            }
        }
    }
    return 0;
}

/* cho_solve() over the envelope (from first[i] on), on the storage of envelope_cholesky;
 * w may alias r. */
static void envelope_solve(int d, const double *K, const long *kb, const int *first,
                           const double *r, double *w)
{
    if (w != r) memcpy(w, r, sizeof(double) * d);
    for (int i = 0; i < d; i++) {
        const double *Ki = K + kb[i];
        double s = w[i];
        for (int j = first[i]; j < i; j++) s -= Ki[j] * w[j];
        w[i] = s / Ki[i];
    }
    for (int i = d - 1; i >= 0; i--) {
        const double *Ki = K + kb[i];
        w[i] /= Ki[i];
        for (int j = first[i]; j < i; j++) w[j] -= Ki[j] * w[i];
    }
}

/* One-sided Jacobi (Hestenes) on the columns of G (rows x cols, column j at
 * G[k * cols + j]): rotate pairs of columns until all are orthogonal, so that G V has
 * orthogonal columns g_j = s_j u_j. The rotations are accumulated into V (cols x cols,
 * initialized to the identity here) unless V is NULL. G (and V) are overwritten. Shared by
 * pinv_solve and the constraint-velocity degradation test (uk_cvel.c). */
static void jacobi_orthogonalize(int rows, int cols, double *G, double *V)
{
    if (V)
        for (int i = 0; i < cols; i++)
            for (int j = 0; j < cols; j++) V[i * cols + j] = (i == j);
    for (int sweep = 0; sweep < JACOBI_MAX_SWEEPS; sweep++) {
        int rotated = 0;
        for (int p = 0; p < cols - 1; p++) {
            for (int q = p + 1; q < cols; q++) {
                double al = 0.0, be = 0.0, ga = 0.0;
                for (int k = 0; k < rows; k++) {
                    double gp = G[k * cols + p], gq = G[k * cols + q];
                    al += gp * gp; be += gq * gq; ga += gp * gq;
                }
                if (ga == 0.0 || fabs(ga) <= 1e-15 * sqrt(al * be)) continue;
                /* a column below 1e-15 of the other is rounding (its singular value is far
                 * below any cut-off): rotating it only re-creates noise, sweep after sweep */
                if (fmin(al, be) <= 1e-30 * fmax(al, be)) continue;
                rotated = 1;
                double zeta = (be - al) / (2.0 * ga);
                double tt = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double cs = 1.0 / sqrt(1.0 + tt * tt), sn = cs * tt;
                for (int k = 0; k < rows; k++) {
                    double gp = G[k * cols + p], gq = G[k * cols + q];
                    G[k * cols + p] = cs * gp - sn * gq;
                    G[k * cols + q] = sn * gp + cs * gq;
                }
                if (V)
                    for (int k = 0; k < cols; k++) {
                        double vp = V[k * cols + p], vq = V[k * cols + q];
                        V[k * cols + p] = cs * vp - sn * vq;
                        V[k * cols + q] = sn * vp + cs * vq;
                    }
            }
        }
        if (!rotated) break;
    }
}

/* Minimum-norm least-squares solution y (n) of B y = r, B (m x n) given as its transpose
 * G = B^T (n x m, column j at G[k * m + j]), by one-sided Jacobi SVD: G V has orthogonal
 * columns g_j = s_j u_j, so y = sum_j g_j (v_j . r) / s_j^2 over s_j > rcond s_max.
 * G and V are overwritten. */
static void pinv_solve(int n, int m, double *G, double *V, const double *r, double *y)
{
    jacobi_orthogonalize(n, m, G, V);
    double smax = 0.0;
    for (int j = 0; j < m; j++) {
        double s2 = 0.0;
        for (int k = 0; k < n; k++) s2 += G[k * m + j] * G[k * m + j];
        if (sqrt(s2) > smax) smax = sqrt(s2);
    }
    for (int k = 0; k < n; k++) y[k] = 0.0;
    for (int j = 0; j < m; j++) {
        double s2 = 0.0, vr = 0.0;
        for (int k = 0; k < n; k++) s2 += G[k * m + j] * G[k * m + j];
        if (!(sqrt(s2) > RANK_RCOND * smax)) continue;
        for (int i = 0; i < m; i++) vr += V[i * m + j] * r[i];
        double coef = vr / s2;
        for (int k = 0; k < n; k++) y[k] += G[k * m + j] * coef;
    }
}

/* ---- Eq. (5) --------------------------------------------------------------------------- */

/* r = b - A x over A's structural nonzeros (nonzero e at A[ai[e]]). Each row's entries
 * are met in ascending column order, the dense loop's order, and the skipped entries are
 * exact zeros: the same r as the dense sweep. */
static void sparse_residual(const cdyn_model_t *md, const double *A, const int *ai,
                            const double *x, const double *b, double *r)
{
    memcpy(r, b, sizeof(double) * md->m);
    for (int e = 0; e < md->nnz; e++) r[md->nz_row[e]] -= A[ai[e]] * x[md->nz_col[e]];
}

/* q_ddot at (t, q, qd); 0 or an ST_* code. */
static int uk_acceleration(cdyn_ws_t *ws, const cdyn_run_t *run, double t, const double *q,
                           const double *qd, const double *p, double *qdd)
{
    const cdyn_model_t *md = ws->md;
    const int n = md->n, m = md->m, mass = md->mass;
    md->terms(t, q, qd, p, ws->M, ws->Q, ws->A, ws->b);
    /* Baumgarte: b - 2 alpha phi_dot - beta^2 phi */
    if (run->formulation == CDYN_FORMULATION_BAUMGARTE && m > 0) {
        md->constraints(t, q, qd, p, ws->phi, ws->g);
        for (int i = 0; i < m; i++)
            ws->b[i] += (i < md->h) ? -2.0 * run->alpha * ws->g[i] - run->beta * run->beta * ws->phi[i]
                                     : -run->alpha * ws->g[i];
    }
    /* a = M^-1 Q */
    if (mass == 0) {
        for (int i = 0; i < n; i++) ws->a[i] = ws->Q[i];
    } else if (mass == 1) {
        for (int i = 0; i < n; i++) if (!isfinite(ws->M[i])) return ST_M_NONFINITE;
        double dmin = INFINITY, dmax = 0.0;
        for (int i = 0; i < n; i++) {
            if (!(ws->M[i] > 0.0)) return ST_M_NOT_PD;
            ws->sq[i] = sqrt(ws->M[i]);
            ws->a[i] = ws->Q[i] / ws->sq[i] / ws->sq[i];
            if (ws->M[i] < dmin) dmin = ws->M[i];
            if (ws->M[i] > dmax) dmax = ws->M[i];
        }
        if (dmin / dmax < MASS_MIN_RECIPROCAL_CONDITION) return ST_M_SINGULAR;
    } else {
        for (int i = 0; i < n * n; i++) if (!isfinite(ws->M[i])) return ST_M_NONFINITE;
        if (cholesky(n, ws->M, ws->L)) return ST_M_NOT_PD;
        double dmin = ws->L[0], dmax = ws->L[0];
        for (int i = 1; i < n; i++) {
            double d = ws->L[i * n + i];
            if (d < dmin) dmin = d;
            if (d > dmax) dmax = d;
        }
        if ((dmin / dmax) * (dmin / dmax) < MASS_MIN_RECIPROCAL_CONDITION) return ST_M_SINGULAR;
        cho_solve(n, ws->L, ws->Q, ws->a);
    }
    if (m == 0) {
        for (int i = 0; i < n; i++) { qdd[i] = ws->a[i]; if (!isfinite(qdd[i])) return ST_ACC_NONFINITE; }
        return 0;
    }
    /* r = b - A a; K = B B^T with B = A L^-T */
    int finite = 1;
    if (mass == 2) {
        for (int i = 0; i < m; i++) {
            double s = ws->b[i];
            for (int j = 0; j < n; j++) s -= ws->A[i * n + j] * ws->a[j];
            ws->r[i] = s;
            finite &= isfinite(s);
        }
        for (int i = 0; i < m * m; i++) ws->K[i] = 0.0;
    } else {
        /* over A's structural nonzeros only (the entries of a row come in ascending
         * column order, as in a dense sweep: the same sums), and only the envelope of K
         * (rows from k_first[i]), the one part the envelope Cholesky reads or writes:
         * O(nnz + envelope) instead of O(m n + m^2) */
        sparse_residual(md, ws->A, ws->ai, ws->a, ws->b, ws->r);
        for (int i = 0; i < m; i++) {
            finite &= isfinite(ws->r[i]);
            for (int k = md->k_first[i]; k <= i; k++) ws->K[ws->kb[i] + k] = 0.0;
        }
    }
    if (mass == 2) {
        for (int c = 0; c < m; c++) {         /* column c of Z = L^-1 A^T */
            for (int i = 0; i < n; i++) {
                double s = ws->A[c * n + i];
                for (int j = 0; j < i; j++) s -= ws->L[i * n + j] * ws->Z[j * m + c];
                ws->Z[i * m + c] = s / ws->L[i * n + i];
            }
        }
        for (int i = 0; i < m; i++)
            for (int k = 0; k <= i; k++) {
                double s = 0.0;
                for (int j = 0; j < n; j++) s += ws->Z[j * m + i] * ws->Z[j * m + k];
                ws->K[i * m + k] = s;
            }
    } else {
        /* structural nonzeros column by column: K_ik += A_ij A_kj / M_jj */
        const int nnz = md->nnz, *nz_row = md->nz_row, *nz_col = md->nz_col, *ai = ws->ai;
        const double *A = ws->A;
        for (int e = 0; e < nnz; ) {
            int j = nz_col[e], e1 = e;
            while (e1 < nnz && nz_col[e1] == j) e1++;
            double inv = mass == 1 ? 1.0 / ws->M[j] : 1.0;
            for (int u = e; u < e1; u++)
                for (int v = e; v < e1; v++) {
                    int i = nz_row[u], k = nz_row[v];
                    if (k <= i) ws->K[ws->kb[i] + k] += A[ai[u]] * A[ai[v]] * inv;
                }
            e = e1;
        }
    }
    const int *envelope = mass == 2 ? NULL : md->k_first;
    for (int i = 0; i < m; i++)
        for (int k = envelope ? envelope[i] : 0; k <= i; k++)
            finite &= isfinite(ws->K[ws->kb[i] + k]);
    if (!finite) return ST_ACC_NONFINITE;   /* engine/dynamics.py returns NaN here */
    int fast = 0;
    if (!run->calibrated_rank
            && (envelope ? envelope_cholesky(m, ws->K, ws->kb, envelope)
                         : cholesky(m, ws->K, ws->K)) == 0) {
        double dmin = ws->K[0], dmax = ws->K[0];
        for (int i = 1; i < m; i++) {
            double d = ws->K[ws->kb[i] + i];
            if (d < dmin) dmin = d;
            if (d > dmax) dmax = d;
        }
        fast = (dmin / dmax) * (dmin / dmax) > GRAM_MIN_RECIPROCAL_CONDITION;
    }
    if (fast) {
        if (envelope) ws->n_envelope++;
        else ws->n_dense++;
        if (envelope) envelope_solve(m, ws->K, ws->kb, envelope, ws->r, ws->w);
        else cho_solve(m, ws->K, ws->r, ws->w);
        if (mass == 2) {
            for (int i = 0; i < n; i++) {     /* y = Z w, then c = L^-T y */
                double s = 0.0;
                for (int k = 0; k < m; k++) s += ws->Z[i * m + k] * ws->w[k];
                ws->yv[i] = s;
            }
        } else {
            for (int i = 0; i < n; i++) ws->c[i] = 0.0;
            for (int e = 0; e < md->nnz; e++)
                ws->c[md->nz_col[e]] += ws->A[ws->ai[e]] * ws->w[md->nz_row[e]];
            if (mass == 1)
                for (int j = 0; j < n; j++) ws->c[j] /= ws->M[j];
        }
    } else {
        ws->n_svd++;
        if (ws_svd_buffers(ws)) return ST_NO_MEMORY;
        /* G = B^T = L^-1 A^T (n x m); for mass 0, 1 from A's nonzeros, every other entry
         * the +0.0 that the dense A's zero (divided by sq) gave */
        if (mass == 2) {
            for (int i = 0; i < n * m; i++) ws->G[i] = ws->Z[i];
        } else {
            for (int i = 0; i < n * m; i++) ws->G[i] = 0.0;
            for (int e = 0; e < md->nnz; e++) {
                const int k = md->nz_row[e], i = md->nz_col[e];
                ws->G[i * m + k] = mass == 1 ? ws->A[ws->ai[e]] / ws->sq[i] : ws->A[ws->ai[e]];
            }
        }
        if (!run->calibrated_rank) pinv_solve(n, m, ws->G, ws->V, ws->r, ws->yv);
        else if (rank_pinv_solve(run, n, m, ws->G, ws->V, ws->r, ws->yv, &ws->rank_margin))
            return ST_RANK_CHANGED;
        if (mass == 1)
            for (int j = 0; j < n; j++) ws->c[j] = ws->yv[j] / ws->sq[j];
        else if (mass == 0)
            for (int j = 0; j < n; j++) ws->c[j] = ws->yv[j];
    }
    if (mass == 2) {
        for (int i = n - 1; i >= 0; i--) {    /* c = L^-T y */
            double s = ws->yv[i];
            for (int j = i + 1; j < n; j++) s -= ws->L[j * n + i] * ws->c[j];
            ws->c[i] = s / ws->L[i * n + i];
        }
    }
    for (int i = 0; i < n; i++) {
        qdd[i] = ws->a[i] + ws->c[i];
        if (!isfinite(qdd[i])) return ST_ACC_NONFINITE;
    }
    return 0;
}

/* dW/dt = w0 + (M q_dot) . q_ddot with M as uk_acceleration left it in ws->M (its diagonal
 * for mass 1, row-major for 2, the identity for 0). */
static double uk_work_rate(cdyn_ws_t *ws, double t, const double *q, const double *qd,
                           const double *p, const double *qdd)
{
    const cdyn_model_t *md = ws->md;
    const int n = md->n;
    double out[2] = {0.0, 0.0};
    md->energy_terms(t, q, qd, p, out);
    double s = out[1];
    for (int i = 0; i < n; i++) {
        double mv;
        if (md->mass == 0) {
            mv = qd[i];
        } else if (md->mass == 1) {
            mv = ws->M[i] * qd[i];
        } else {
            mv = 0.0;
            for (int j = 0; j < n; j++) mv += ws->M[i * n + j] * qd[j];
        }
        s += mv * qdd[i];
    }
    return s;
}

/* First-order right-hand side f = [q_dot, q_ddot] (and dW/dt); on failure the evaluation
 * point is copied to err_y and its time to run->err_t. */
static int rhs(cdyn_ws_t *ws, cdyn_run_t *run, double t, const double *y, const double *p,
               double *f, double *err_y)
{
    if (run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY)
        return cv_rhs(ws, run, t, y, p, f, err_y);
    const cdyn_model_t *md = ws->md;
    const int n = md->n;
    run->nfev++;
    int st = uk_acceleration(ws, run, t, y, y + n, p, f + n);
    if (st) {
        run->err_t = t;
        memcpy(err_y, y, sizeof(double) * CDYN_NY(md));
        return st;
    }
    memcpy(f, y + n, sizeof(double) * n);
    if (md->nw) {
        f[2 * n] = uk_work_rate(ws, t, y, y + n, p, f + n) / run->work_scale;
        if (!isfinite(f[2 * n])) {
            run->err_t = t;
            memcpy(err_y, y, sizeof(double) * CDYN_NY(md));
            return ST_ACC_NONFINITE;
        }
    }
    if (md->ns && (st = sens_rate(ws, run, t, y, p, f))) {
        run->err_t = t;
        memcpy(err_y, y, sizeof(double) * CDYN_NY(md));
        return st;
    }
    return 0;
}

static double rms(const double *x, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; i++) s += x[i] * x[i];
    return sqrt(s) / sqrt((double)n);
}

/* ---- exported ----------------------------------------------------------------------------- */

/* The model's sizes [n, m, h, np, ninv, mass, nw, nev] into out (8); -1 (out untouched) when
 * the descriptor was generated for another version of cdyn_model.h. */
int cdyn_sizes(const cdyn_model_t *md, int *out)
{
    if (md->abi != CDYN_MODEL_ABI) return -1;
    out[0] = md->n; out[1] = md->m; out[2] = md->h; out[3] = md->np; out[4] = md->ninv;
    out[5] = md->mass; out[6] = md->nw; out[7] = md->nev;
    return 0;
}

/* [E, w0] at one state (zeros without the energy balance). */
int cdyn_energy(const cdyn_model_t *md, double t, const double *q, const double *qd,
                const double *p, double *out)
{
    out[0] = out[1] = 0.0;
    md->energy_terms(t, q, qd, p, out);
    return 0;
}

/* E at N samples (N,). */
int cdyn_energy_samples(const cdyn_model_t *md, long count, const double *t, const double *q,
                        const double *qd, const double *p, double *E)
{
    const int n = md->n;
    double out[2];
    for (long s = 0; s < count; s++) {
        out[0] = out[1] = 0.0;
        md->energy_terms(t[s], q + s * n, qd + s * n, p, out);
        E[s] = out[0];
    }
    return 0;
}

/* f = [q_dot, q_ddot] at (t, y); err_y (2n) receives the state on failure. */
int cdyn_rhs(const cdyn_model_t *md, cdyn_run_t *run, const double *p, double t,
             const double *y, double *f, double *err_y, const int *cv_index,
             double *cv_qd_dep)
{
    cdyn_ws_t *ws = ws_new(md);
    if (!ws) return ST_NO_MEMORY;
    const int cv = run->formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY;
    if (cv && cv_load(ws, cv_index, cv_qd_dep)) { ws_free(ws); return ST_NO_MEMORY; }
    int st = rhs(ws, run, t, y, p, f, err_y);
    if (cv) memcpy(cv_qd_dep, ws->qd_dep, sizeof(double) * ws->n_dep);
    ws_flush_counts(ws, run);
    ws_free(ws);
    return st;
}

/* M (n x n dense), Q (n), A (m x n, the packed A scattered), b (m) at one state. */
int cdyn_terms_dense(const cdyn_model_t *md, double t, const double *q, const double *qd,
                     const double *p, double *M, double *Q, double *A, double *b)
{
    const int n = md->n, m = md->m;
    cdyn_ws_t *ws = ws_new(md);
    if (!ws) return ST_NO_MEMORY;
    md->terms(t, q, qd, p, ws->M, ws->Q, ws->A, ws->b);
    for (int i = 0; i < n * n; i++) M[i] = 0.0;
    if (md->mass == 2) {
        memcpy(M, ws->M, sizeof(double) * n * n);
    } else {
        for (int i = 0; i < n; i++) M[i * n + i] = md->mass == 0 ? 1.0 : ws->M[i];
    }
    memcpy(Q, ws->Q, sizeof(double) * n);
    if (m > 0) {
        for (long i = 0; i < (long)m * n; i++) A[i] = 0.0;
        for (int e = 0; e < md->nnz; e++)
            A[md->nz_row[e] * n + md->nz_col[e]] = ws->A[ws->ai[e]];
        memcpy(b, ws->b, sizeof(double) * m);
    }
    ws_free(ws);
    return 0;
}

/* A's structural nonzeros (nnz, in the descriptor's order nz_row / nz_col) at one state:
 * the entries cdyn_terms_dense scatters into its dense A, without the m x n array (the
 * rank calibration of a large family reads A sparse: 144 MB dense at 3000 links). */
int cdyn_constraint_nonzeros(const cdyn_model_t *md, double t, const double *q,
                             const double *qd, const double *p, double *A_nz)
{
    cdyn_ws_t *ws = ws_new(md);
    if (!ws) return ST_NO_MEMORY;
    md->terms(t, q, qd, p, ws->M, ws->Q, ws->A, ws->b);
    for (int e = 0; e < md->nnz; e++) A_nz[e] = ws->A[ws->ai[e]];
    ws_free(ws);
    return 0;
}

/* The bytes a workspace of model md takes before any lazy buffer (ws_new's block), and
 * with the buffers formulation `formulation` (a CDYN_FORMULATION_* code) always allocates
 * (constraint-velocity's Jv, JD, G and V); into out (2). The dense fallbacks (the SVD's G
 * and V, the projection's dense A and Gram matrix) come on top only when a run takes
 * them. */
int cdyn_ws_bytes(const cdyn_model_t *md, int formulation, long *out)
{
    const size_t n = md->n, m = md->m, block = ws_block_bytes(md);
    size_t total = block;
    if (formulation == CDYN_FORMULATION_CONSTRAINT_VELOCITY)
        total += sizeof(double) * (m * n + m * m + n * m + m * m);
    out[0] = (long)block;
    out[1] = (long)total;
    return 0;
}

/* Residuals at N samples: phi (N x h), g = [phi_dot; psi] (N x m), invariants (N x k). */
int cdyn_residuals(const cdyn_model_t *md, long count, const double *t, const double *q,
                   const double *qd, const double *p, double *phi, double *g, double *inv)
{
    const int n = md->n, m = md->m, h = md->h, ninv = md->ninv;
    double ph[h > 0 ? h : 1], gg[m > 0 ? m : 1];
    for (long s = 0; s < count; s++) {
        if (m > 0) {
            md->constraints(t[s], q + s * n, qd + s * n, p, ph, gg);
            for (int i = 0; i < h; i++) phi[s * h + i] = ph[i];
            for (int i = 0; i < m; i++) g[s * m + i] = gg[i];
        }
        if (ninv > 0) md->invariants(t[s], q + s * n, qd + s * n, p, inv + s * ninv);
    }
    return 0;
}

/* scipy's select_initial_step for an explicit Runge-Kutta method of error order `order`
 * (DOP853: 7, RK45: 4) from (t, y) with f = f(t, y); sets run->h_abs. f_new, yt and scale
 * (ny each) are scratch. Returns rhs's status. */
static int initial_step(cdyn_ws_t *ws, cdyn_run_t *run, int ny, double t, const double *y,
                        const double *f, const double *p, int order, double *f_new,
                        double *yt, double *scale, double *err_y)
{
    const double t1 = run->t1, rtol = run->rtol;
    double interval = fabs(t1 - t), d0, d1, d2, h0, h1;
    int st;
    for (int i = 0; i < ny; i++) scale[i] = CDYN_ATOL(run, i) + fabs(y[i]) * rtol;
    for (int i = 0; i < ny; i++) yt[i] = y[i] / scale[i];
    d0 = rms(yt, ny);
    for (int i = 0; i < ny; i++) yt[i] = f[i] / scale[i];
    d1 = rms(yt, ny);
    h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (h0 > interval) h0 = interval;
    for (int i = 0; i < ny; i++) yt[i] = y[i] + h0 * f[i];
    if ((st = rhs(ws, run, t + h0, yt, p, f_new, err_y))) return st;
    for (int i = 0; i < ny; i++) yt[i] = (f_new[i] - f[i]) / scale[i];
    d2 = rms(yt, ny) / h0;
    if (d1 <= 1e-15 && d2 <= 1e-15) h1 = fmax(1e-6, h0 * 1e-3);
    else h1 = pow(0.01 / fmax(d1, d2), 1.0 / (order + 1));
    double h = 100 * h0;
    if (h1 < h) h = h1;
    if (interval < h) h = interval;
    run->h_abs = h;
    return 0;
}

