/* cdyn compiled backend: Radau's banded Newton solve, where the Jacobian is banded.
 *
 * Included by cdyn_drivers.c before uk_radau5.c (it uses uk_dop853.c's workspace and
 * rhs()). A model whose accelerations depend only on nearby coordinates (no constraints,
 * identity or diagonal mass: an unconstrained spring chain) says so in its descriptor:
 * md->acc_band1 = 1 + b, where q_ddot_i depends on q_j and q_dot_j only for |i - j| <= b
 * (engine/compiled/family_codegen.py derives b from the force templates' members).
 *
 * The first-order Jacobian of y = [q; q_dot] is then not banded (its block d q_dot/d q_dot
 * = I sits n columns right of the diagonal), but in the interleaved order
 * (q_1, q_dot_1, q_2, q_dot_2, ...) it is: with position 2k for q_k and 2k + 1 for q_dot_k,
 * row q_k has only column q_dot_k (offset +1), and row q_dot_i has columns q_j
 * (offset 2(j - i) - 1) and q_dot_j (offset 2(j - i)), |i - j| <= b, so the lower
 * bandwidth is ml = 2b + 1 and the upper mu = max(2b, 1). In that order:
 *
 *   - the finite-difference Jacobian perturbs the columns in ml + mu + 1 groups (columns
 *     c with the same c mod (ml + mu + 1) share no row: Curtis, Powell and Reid), one
 *     right-hand side each instead of one per column;
 *   - the two iteration matrices (mu_real/h I - J, complex (alpha + i beta)/h I - J) are
 *     factored by a banded LU with partial pivoting (LAPACK gbtrf's algorithm: the row
 *     swaps fill up to ml more upper diagonals), O(ny ml (ml + mu)) instead of O(ny^3),
 *     in O(ny (ml + mu)) storage instead of ny^2.
 *
 * Each column's increment is the dense path's (radau_fd_jacobian), and a row's entry is
 * computed from the same two evaluations of that row, so the banded Jacobian's entries are
 * those of the dense one; the solves differ from the dense LU's by rounding.
 */

#include <complex.h>

/* Below this state size the dense path runs (cdyn_radau_set_band_min changes it, for
 * benchmarks and tests). Measured on specs/families/spring_chain.yaml (b = 3: ml = 7,
 * mu = 6): the banded path is faster per step from ny = 24 (N = 6) on and at N = 3 about
 * even; the dense path stays for the small specs, whose results stay bit for bit. */
#define BAND_MIN_NY_DEFAULT 32
static int band_min_ny = BAND_MIN_NY_DEFAULT;

/* Sets the smallest state size of the banded path (<= 0: the default); returns the
 * previous one. */
int cdyn_radau_set_band_min(int ny_min)
{
    int previous = band_min_ny;
    band_min_ny = ny_min > 0 ? ny_min : BAND_MIN_NY_DEFAULT;
    return previous;
}

typedef struct cdyn_band {
    int ny, ml, mu;
    int wj, wlu;                    /* row widths: ml + mu + 1 (J), 2 ml + mu + 1 (LU) */
    int *pos;                       /* pos[k]: position of state entry k, interleaved */
    int *entry;                     /* entry[c]: the state entry at position c */
    double *J;                      /* ny x wj: (r, c) at r * wj + (c - r + ml) */
    double *LUr; int *pivr;         /* ny x wlu: (r, c) at r * wlu + (c - r + ml) */
    double complex *LUc; int *pivc;
    double *tr; double complex *tc; /* right-hand sides in the interleaved order */
    double *delta;                  /* the increments of one group's columns */
} cdyn_band_t;

static void band_free(cdyn_band_t *b)
{
    if (!b) return;
    free(b->pos); free(b->entry); free(b->J); free(b->LUr); free(b->pivr); free(b->LUc);
    free(b->pivc); free(b->tr); free(b->tc); free(b->delta);
    free(b);
}

/* The banded workspace of a model that has a usable band (NULL otherwise: the dense path;
 * *no_memory is set when the band applied but its arrays could not be allocated). */
static cdyn_band_t *band_new(const cdyn_model_t *md, int *no_memory)
{
    *no_memory = 0;
    const int n = md->n, ny = CDYN_NY(md);
    if (md->acc_band1 <= 0 || md->m != 0 || md->nw != 0 || md->acc_jac || ny < band_min_ny)
        return NULL;
    const int hb = md->acc_band1 - 1;
    const int ml = 2 * hb + 1, mu = hb > 0 ? 2 * hb : 1;
    if (ml + mu + 1 >= ny) return NULL;     /* no narrower than dense */
    cdyn_band_t *b = calloc(1, sizeof(cdyn_band_t));
    if (!b) { *no_memory = 1; return NULL; }
    const size_t d = (size_t)ny;
    b->ny = ny; b->ml = ml; b->mu = mu; b->wj = ml + mu + 1; b->wlu = 2 * ml + mu + 1;
    b->pos = malloc(sizeof(int) * d); b->entry = malloc(sizeof(int) * d);
    b->J = calloc(d * b->wj, sizeof(double));
    b->LUr = malloc(sizeof(double) * d * b->wlu); b->pivr = malloc(sizeof(int) * d);
    b->LUc = malloc(sizeof(double complex) * d * b->wlu); b->pivc = malloc(sizeof(int) * d);
    b->tr = malloc(sizeof(double) * d); b->tc = malloc(sizeof(double complex) * d);
    b->delta = malloc(sizeof(double) * d);
    if (!b->pos || !b->entry || !b->J || !b->LUr || !b->pivr || !b->LUc || !b->pivc ||
        !b->tr || !b->tc || !b->delta) {
        band_free(b);
        *no_memory = 1;
        return NULL;
    }
    for (int k = 0; k < n; k++) {
        b->pos[k] = 2 * k;
        b->pos[n + k] = 2 * k + 1;
    }
    for (int k = 0; k < ny; k++) b->entry[b->pos[k]] = k;
    return b;
}

#define BAND_AT(AB, w, ml, i, j) (AB)[(size_t)(i) * (size_t)(w) + (size_t)((j) - (i) + (ml))]

/* In-place banded LU with partial pivoting of the d x d matrix AB (row width w = 2 ml +
 * mu + 1, the ml upper diagonals above mu zero on entry): 0, or -1 when a pivot is zero
 * or not finite. The multipliers stay in the rows where they were computed (LAPACK's
 * convention): the solve applies each swap and its column's elimination in turn. */
#define CDYN_BAND_LU(NAME, T, ABS)                                                         \
    static int NAME(int d, int ml, int mu, T *AB, int *piv)                               \
    {                                                                                      \
        const int w = 2 * ml + mu + 1;                                                     \
        for (int k = 0; k < d; k++) {                                                      \
            const int last = k + ml < d - 1 ? k + ml : d - 1;                              \
            const int jend = k + ml + mu < d - 1 ? k + ml + mu : d - 1;                    \
            int p = k;                                                                     \
            double best = ABS(BAND_AT(AB, w, ml, k, k));                                   \
            for (int i = k + 1; i <= last; i++) {                                          \
                double a = ABS(BAND_AT(AB, w, ml, i, k));                                  \
                if (a > best) { best = a; p = i; }                                         \
            }                                                                              \
            piv[k] = p;                                                                    \
            if (!(best > 0.0) || !isfinite(best)) return -1;                               \
            if (p != k)                                                                    \
                for (int j = k; j <= jend; j++) {                                          \
                    T s = BAND_AT(AB, w, ml, k, j);                                        \
                    BAND_AT(AB, w, ml, k, j) = BAND_AT(AB, w, ml, p, j);                   \
                    BAND_AT(AB, w, ml, p, j) = s;                                          \
                }                                                                          \
            const T inv = 1.0 / BAND_AT(AB, w, ml, k, k);                                  \
            for (int i = k + 1; i <= last; i++) {                                          \
                const T l = BAND_AT(AB, w, ml, i, k) * inv;                                \
                BAND_AT(AB, w, ml, i, k) = l;                                              \
                if (l != 0.0)                                                              \
                    for (int j = k + 1; j <= jend; j++)                                    \
                        BAND_AT(AB, w, ml, i, j) -= l * BAND_AT(AB, w, ml, k, j);          \
            }                                                                              \
        }                                                                                  \
        return 0;                                                                          \
    }                                                                                      \
    static void NAME##_solve(int d, int ml, int mu, const T *AB, const int *piv, T *x)     \
    {                                                                                      \
        const int w = 2 * ml + mu + 1;                                                     \
        for (int k = 0; k < d; k++) {                                                      \
            if (piv[k] != k) { T s = x[k]; x[k] = x[piv[k]]; x[piv[k]] = s; }              \
            const int last = k + ml < d - 1 ? k + ml : d - 1;                              \
            for (int i = k + 1; i <= last; i++) x[i] -= BAND_AT(AB, w, ml, i, k) * x[k];   \
        }                                                                                  \
        for (int i = d - 1; i >= 0; i--) {                                                 \
            const int jend = i + ml + mu < d - 1 ? i + ml + mu : d - 1;                    \
            T s = x[i];                                                                    \
            for (int j = i + 1; j <= jend; j++) s -= BAND_AT(AB, w, ml, i, j) * x[j];      \
            x[i] = s / BAND_AT(AB, w, ml, i, i);                                           \
        }                                                                                  \
    }

CDYN_BAND_LU(band_lu_real, double, fabs)
CDYN_BAND_LU(band_lu_complex, double complex, cabs)

/* The finite-difference Jacobian in the band (see the file's comment): f holds f(t, y);
 * yt and fd are ny scratch vectors. The increments are radau_fd_jacobian's. */
static int band_fd_jacobian(cdyn_band_t *b, cdyn_ws_t *ws, cdyn_run_t *run, const double *p,
                            double t, const double *y, const double *f, double *yt,
                            double *fd, double *err_y, double eps, double floor_)
{
    const int ny = b->ny, ml = b->ml, mu = b->mu, groups = b->wj;
    int st;
    memcpy(yt, y, sizeof(double) * ny);
    for (int g = 0; g < groups; g++) {
        for (int c = g; c < ny; c += groups) {
            const int k = b->entry[c];
            double delta = sqrt(eps * fmax(floor_, fabs(y[k])));
            yt[k] = y[k] + delta;
            b->delta[c] = yt[k] - y[k];
        }
        if ((st = rhs(ws, run, t, yt, p, fd, err_y))) return st;
        for (int c = g; c < ny; c += groups) {
            const int r0 = c - mu > 0 ? c - mu : 0, r1 = c + ml < ny - 1 ? c + ml : ny - 1;
            for (int r = r0; r <= r1; r++) {
                const int i = b->entry[r];
                BAND_AT(b->J, b->wj, ml, r, c) = (fd[i] - f[i]) / b->delta[c];
            }
            yt[b->entry[c]] = y[b->entry[c]];
        }
    }
    return 0;
}

/* Factor mr I - J and mc I - J in the band: 0, or -1 when one is singular. */
static int band_factor(cdyn_band_t *b, double mr, double complex mc)
{
    const int ny = b->ny, ml = b->ml, mu = b->mu, wj = b->wj, wlu = b->wlu;
    for (int r = 0; r < ny; r++) {
        double *lr = b->LUr + (size_t)r * wlu;
        double complex *lc = b->LUc + (size_t)r * wlu;
        const double *jr = b->J + (size_t)r * wj;
        for (int s = 0; s < wj; s++) { lr[s] = -jr[s]; lc[s] = -jr[s]; }
        for (int s = wj; s < wlu; s++) { lr[s] = 0.0; lc[s] = 0.0; }
        lr[ml] += mr;
        lc[ml] += mc;
    }
    if (band_lu_real(ny, ml, mu, b->LUr, b->pivr)) return -1;
    return band_lu_complex(ny, ml, mu, b->LUc, b->pivc);
}

/* x (ny, the state's order) := (mr I - J)^-1 x, by the factors of band_factor. */
static void band_solve_real(cdyn_band_t *b, double *x)
{
    for (int k = 0; k < b->ny; k++) b->tr[b->pos[k]] = x[k];
    band_lu_real_solve(b->ny, b->ml, b->mu, b->LUr, b->pivr, b->tr);
    for (int k = 0; k < b->ny; k++) x[k] = b->tr[b->pos[k]];
}

static void band_solve_complex(cdyn_band_t *b, double complex *x)
{
    for (int k = 0; k < b->ny; k++) b->tc[b->pos[k]] = x[k];
    band_lu_complex_solve(b->ny, b->ml, b->mu, b->LUc, b->pivc, b->tc);
    for (int k = 0; k < b->ny; k++) x[k] = b->tc[b->pos[k]];
}

/* Tests: solve A x = b (d x d dense row-major A, lower/upper bandwidths ml, mu: entries
 * outside are ignored) by the banded LU, real and, with complex_too, (1 + i/2) A x =
 * (1 + i/2) b by the complex one (-2 when its x differs from the real x by more than
 * 1e-8 relative). x overwrites b; 0, -1 (singular) or -2. */
int cdyn_band_solve_test(int d, int ml, int mu, const double *A, double *b, int complex_too)
{
    const int w = 2 * ml + mu + 1;
    double *AB = calloc((size_t)d * w, sizeof(double));
    double complex *ABc = calloc((size_t)d * w, sizeof(double complex));
    double complex *bc = malloc(sizeof(double complex) * d);
    int *piv = malloc(sizeof(int) * d);
    int st = -1;
    if (AB && ABc && bc && piv) {
        for (int i = 0; i < d; i++) {
            bc[i] = b[i] * (1.0 + 0.5 * I);
            for (int j = i - ml; j <= i + mu; j++)
                if (j >= 0 && j < d) {
                    BAND_AT(AB, w, ml, i, j) = A[i * d + j];
                    BAND_AT(ABc, w, ml, i, j) = A[i * d + j] * (1.0 + 0.5 * I);
                }
        }
        st = band_lu_real(d, ml, mu, AB, piv);
        if (!st) band_lu_real_solve(d, ml, mu, AB, piv, b);
        if (!st && complex_too) {
            st = band_lu_complex(d, ml, mu, ABc, piv);
            if (!st) {
                band_lu_complex_solve(d, ml, mu, ABc, piv, bc);
                for (int i = 0; i < d; i++)
                    if (!(cabs(bc[i] - b[i]) <= 1e-8 * (1.0 + fabs(b[i])))) st = -2;
            }
        }
    }
    free(AB); free(ABc); free(bc); free(piv);
    return st;
}
