/* cdyn compiled backend: Radau's banded Newton solve, where the Jacobian is banded.
 *
 * Included by cdyn_drivers.c before uk_radau5.c (it uses uk_dop853.c's workspace and
 * rhs()). A model whose accelerations depend only on nearby coordinates (no constraints,
 * identity or diagonal mass: an unconstrained spring chain) says so in its descriptor:
 * md->acc_band1 = 1 + b, where q_ddot_i depends on q_j and q_dot_j only for |i - j| <= b
 * (engine/compiled/family_codegen.py derives b from the force templates' members).
 *
 * The Jacobian of f = [q_dot; q_ddot] is J = [[0, I], [Jq, Jv]] with Jq = d q_ddot/d q and
 * Jv = d q_ddot/d q_dot banded (half-bandwidth b). Each Newton system of Radau,
 * (gamma I - J) [a; v] = [r1; r2] with gamma = mu_real/h (real) or (alpha + i beta)/h
 * (complex), is solved through its n x n Schur complement (the identity block eliminated):
 *
 *     v = gamma a - r1,    (gamma^2 I - gamma Jv - Jq) a = r2 + (gamma I - Jv) r1,
 *
 * whose matrix S is banded like Jq and Jv. So:
 *
 *   - the finite-difference Jacobian perturbs the q columns, then the q_dot columns, in
 *     2b + 1 groups each (columns j with the same j mod (2b + 1) share no row: Curtis,
 *     Powell and Reid): 2 (2b + 1) right-hand sides instead of 2n;
 *   - the two S are factored by a banded LU with partial pivoting (LAPACK gbtrf's
 *     algorithm: the row swaps fill b more upper diagonals), O(n b^2) instead of
 *     O((2n)^3), in O(n b) storage instead of (2n)^2.
 *
 * Each column's increment is the dense path's (radau_fd_jacobian), and a row's entry is
 * computed from the same two evaluations of that row, so the banded Jacobian's entries are
 * those of the dense one (its rows [0, I] are exact there too); the solves differ from
 * the dense LU's by rounding.
 */

#include <complex.h>

/* Below this state size the dense path runs (cdyn_radau_set_band_min changes it, for
 * benchmarks and tests). Measured on specs/families/spring_chain.yaml (b = 3, t_end 0.2,
 * stepping time per step, best of 5): the band applies from N = 4 (n = 8 > 2b + 1) and
 * is faster there already (13 against 142 us a step; 14 against 329 at N = 8, 50
 * against 742 at N = 12), so the threshold only keeps the smallest systems dense. */
#define BAND_MIN_NY_DEFAULT 16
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
    int n, hb;                      /* coordinates, half-bandwidth b */
    int wj, wlu;                    /* row widths: 2b + 1 (Jq, Jv), 3b + 1 (the LUs) */
    double *Jq, *Jv;                /* n x wj: (i, j) at i * wj + (j - i + b) */
    double *LUr; int *pivr;         /* n x wlu: (i, j) at i * wlu + (j - i + b) */
    double complex *LUc; int *pivc;
    double gamma_r;                 /* the gammas of the current factors */
    double complex gamma_c;
    double *tr; double complex *tc; /* right-hand sides of the n x n systems */
    double *delta;                  /* the increments of one group's columns */
} cdyn_band_t;

static void band_free(cdyn_band_t *b)
{
    if (!b) return;
    free(b->Jq); free(b->Jv); free(b->LUr); free(b->pivr); free(b->LUc); free(b->pivc);
    free(b->tr); free(b->tc); free(b->delta);
    free(b);
}

/* The banded workspace of a model that has a usable band (NULL otherwise: the dense path;
 * *no_memory is set when the band applied but its arrays could not be allocated). */
static cdyn_band_t *band_new(const cdyn_model_t *md, int *no_memory)
{
    *no_memory = 0;
    const int n = md->n, ny = CDYN_NY(md);
    /* the Schur complement covers y = [q, q_dot] only: not a state with the energy
     * balance's W or forward sensitivities S after it (ns > 0: their Newton increments
     * would be left unsolved) */
    if (md->acc_band1 <= 0 || md->m != 0 || md->nw != 0 || md->ns != 0 || md->acc_jac ||
            ny < band_min_ny)
        return NULL;
    const int hb = md->acc_band1 - 1;
    if (2 * hb + 1 >= n) return NULL;       /* no narrower than dense */
    cdyn_band_t *b = calloc(1, sizeof(cdyn_band_t));
    if (!b) { *no_memory = 1; return NULL; }
    const size_t d = (size_t)n;
    b->n = n; b->hb = hb; b->wj = 2 * hb + 1; b->wlu = 3 * hb + 1;
    b->Jq = calloc(d * b->wj, sizeof(double)); b->Jv = calloc(d * b->wj, sizeof(double));
    b->LUr = malloc(sizeof(double) * d * b->wlu); b->pivr = malloc(sizeof(int) * d);
    b->LUc = malloc(sizeof(double complex) * d * b->wlu); b->pivc = malloc(sizeof(int) * d);
    b->tr = malloc(sizeof(double) * d); b->tc = malloc(sizeof(double complex) * d);
    b->delta = malloc(sizeof(double) * d);
    if (!b->Jq || !b->Jv || !b->LUr || !b->pivr || !b->LUc || !b->pivc || !b->tr || !b->tc ||
        !b->delta) {
        band_free(b);
        *no_memory = 1;
        return NULL;
    }
    return b;
}

#define BAND_AT(AB, w, ml, i, j) (AB)[(size_t)(i) * (size_t)(w) + (size_t)((j) - (i) + (ml))]

/* In-place banded LU with partial pivoting of the d x d matrix AB (row width w = 2 ml +
 * mu + 1, the ml upper diagonals above mu zero on entry): 0, or -1 when a pivot is zero
 * or not finite. The multipliers stay in the rows where they were computed (LAPACK's
 * convention): the solve applies each swap and its column's elimination in turn. */
static int band_lu_real(int d, int ml, int mu, double *AB, int *piv)
{
    const int w = 2 * ml + mu + 1;
    for (int k = 0; k < d; k++) {
        const int last = k + ml < d - 1 ? k + ml : d - 1;
        const int jend = k + ml + mu < d - 1 ? k + ml + mu : d - 1;
        int p = k;
        double best = fabs(BAND_AT(AB, w, ml, k, k));
        for (int i = k + 1; i <= last; i++) {
            double a = fabs(BAND_AT(AB, w, ml, i, k));
            if (a > best) { best = a; p = i; }
        }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k)
            for (int j = k; j <= jend; j++) {
                double s = BAND_AT(AB, w, ml, k, j);
                BAND_AT(AB, w, ml, k, j) = BAND_AT(AB, w, ml, p, j);
                BAND_AT(AB, w, ml, p, j) = s;
            }
        const double inv = 1.0 / BAND_AT(AB, w, ml, k, k);
        const double *rk = &BAND_AT(AB, w, ml, k, 0);
        for (int i = k + 1; i <= last; i++) {
            double *ri = &BAND_AT(AB, w, ml, i, 0);
            const double l = ri[k] * inv;
            ri[k] = l;
            if (l != 0.0)
                for (int j = k + 1; j <= jend; j++) ri[j] -= l * rk[j];
        }
    }
    return 0;
}

static void band_lu_real_solve(int d, int ml, int mu, const double *AB, const int *piv,
                               double *x)
{
    const int w = 2 * ml + mu + 1;
    for (int k = 0; k < d; k++) {
        if (piv[k] != k) { double s = x[k]; x[k] = x[piv[k]]; x[piv[k]] = s; }
        const int last = k + ml < d - 1 ? k + ml : d - 1;
        for (int i = k + 1; i <= last; i++) x[i] -= BAND_AT(AB, w, ml, i, k) * x[k];
    }
    for (int i = d - 1; i >= 0; i--) {
        const int jend = i + ml + mu < d - 1 ? i + ml + mu : d - 1;
        const double *ri = &BAND_AT(AB, w, ml, i, 0);
        double s = x[i];
        for (int j = i + 1; j <= jend; j++) s -= ri[j] * x[j];
        x[i] = s / ri[i];
    }
}

/* The complex LU and solve, the same algorithm. Products and the pivot's inverse are
 * written out in real arithmetic: C99's complex * and / call the library's
 * inf/nan-careful __muldc3 and __divdc3 (the dense LU's cost), and the pivots' magnitude
 * is |re| + |im| (LAPACK's izamax): no hypot per entry. The entries are finite here (a
 * finite J, a finite h). */
#define CRE(z) (__real__ (z))  /* GNU C: the parts as lvalues (-std=gnu99) */
#define CIM(z) (__imag__ (z))
static int band_lu_complex(int d, int ml, int mu, double complex *AB, int *piv)
{
    const int w = 2 * ml + mu + 1;
    for (int k = 0; k < d; k++) {
        const int last = k + ml < d - 1 ? k + ml : d - 1;
        const int jend = k + ml + mu < d - 1 ? k + ml + mu : d - 1;
        int p = k;
        double best = fabs(CRE(BAND_AT(AB, w, ml, k, k))) + fabs(CIM(BAND_AT(AB, w, ml, k, k)));
        for (int i = k + 1; i <= last; i++) {
            double a = fabs(CRE(BAND_AT(AB, w, ml, i, k))) + fabs(CIM(BAND_AT(AB, w, ml, i, k)));
            if (a > best) { best = a; p = i; }
        }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k)
            for (int j = k; j <= jend; j++) {
                double complex s = BAND_AT(AB, w, ml, k, j);
                BAND_AT(AB, w, ml, k, j) = BAND_AT(AB, w, ml, p, j);
                BAND_AT(AB, w, ml, p, j) = s;
            }
        const double complex *rk = &BAND_AT(AB, w, ml, k, 0);
        /* 1 / (a + ib) = (a - ib) / (a^2 + b^2), scaled by the larger part (Smith) */
        const double a = CRE(rk[k]), b = CIM(rk[k]);
        double inv_re, inv_im;
        if (fabs(a) >= fabs(b)) {
            const double r = b / a, den = a + b * r;
            inv_re = 1.0 / den; inv_im = -r / den;
        } else {
            const double r = a / b, den = a * r + b;
            inv_re = r / den; inv_im = -1.0 / den;
        }
        for (int i = k + 1; i <= last; i++) {
            double complex *ri = &BAND_AT(AB, w, ml, i, 0);
            const double xr = CRE(ri[k]), xi = CIM(ri[k]);
            const double lr = xr * inv_re - xi * inv_im, li = xr * inv_im + xi * inv_re;
            CRE(ri[k]) = lr; CIM(ri[k]) = li;
            if (lr != 0.0 || li != 0.0)
                for (int j = k + 1; j <= jend; j++) {
                    const double ur = CRE(rk[j]), ui = CIM(rk[j]);
                    CRE(ri[j]) -= lr * ur - li * ui;
                    CIM(ri[j]) -= lr * ui + li * ur;
                }
        }
    }
    return 0;
}

static void band_lu_complex_solve(int d, int ml, int mu, const double complex *AB,
                                  const int *piv, double complex *x)
{
    const int w = 2 * ml + mu + 1;
    for (int k = 0; k < d; k++) {
        if (piv[k] != k) { double complex s = x[k]; x[k] = x[piv[k]]; x[piv[k]] = s; }
        const int last = k + ml < d - 1 ? k + ml : d - 1;
        const double br = CRE(x[k]), bi = CIM(x[k]);
        for (int i = k + 1; i <= last; i++) {
            const double complex l = BAND_AT(AB, w, ml, i, k);
            CRE(x[i]) -= CRE(l) * br - CIM(l) * bi;
            CIM(x[i]) -= CRE(l) * bi + CIM(l) * br;
        }
    }
    for (int i = d - 1; i >= 0; i--) {
        const int jend = i + ml + mu < d - 1 ? i + ml + mu : d - 1;
        const double complex *ri = &BAND_AT(AB, w, ml, i, 0);
        double sr = CRE(x[i]), si = CIM(x[i]);
        for (int j = i + 1; j <= jend; j++) {
            sr -= CRE(ri[j]) * CRE(x[j]) - CIM(ri[j]) * CIM(x[j]);
            si -= CRE(ri[j]) * CIM(x[j]) + CIM(ri[j]) * CRE(x[j]);
        }
        /* s / u by Smith's algorithm */
        const double a = CRE(ri[i]), b = CIM(ri[i]);
        if (fabs(a) >= fabs(b)) {
            const double r = b / a, den = a + b * r;
            CRE(x[i]) = (sr + si * r) / den; CIM(x[i]) = (si - sr * r) / den;
        } else {
            const double r = a / b, den = a * r + b;
            CRE(x[i]) = (sr * r + si) / den; CIM(x[i]) = (si * r - sr) / den;
        }
    }
}

/* Jq and Jv by finite differences in column groups (see the file's comment): f holds
 * f(t, y); yt and fd are ny scratch vectors. The increments are radau_fd_jacobian's. */
static int band_fd_jacobian(cdyn_band_t *b, cdyn_ws_t *ws, cdyn_run_t *run, const double *p,
                            double t, const double *y, const double *f, double *yt,
                            double *fd, double *err_y, double eps, double floor_)
{
    const int n = b->n, hb = b->hb, groups = b->wj;
    int st;
    memcpy(yt, y, sizeof(double) * 2 * n);
    for (int part = 0; part < 2; part++) {      /* q columns, then q_dot columns */
        double *Jp = part ? b->Jv : b->Jq;
        for (int g = 0; g < groups; g++) {
            for (int j = g; j < n; j += groups) {
                const int k = part * n + j;
                double delta = sqrt(eps * fmax(floor_, fabs(y[k])));
                yt[k] = y[k] + delta;
                b->delta[j] = yt[k] - y[k];
            }
            if ((st = rhs(ws, run, t, yt, p, fd, err_y))) return st;
            for (int j = g; j < n; j += groups) {
                const int i0 = j - hb > 0 ? j - hb : 0, i1 = j + hb < n - 1 ? j + hb : n - 1;
                for (int i = i0; i <= i1; i++)
                    Jp[(size_t)i * b->wj + (j - i + hb)] = (fd[n + i] - f[n + i]) / b->delta[j];
                yt[part * n + j] = y[part * n + j];
            }
        }
    }
    return 0;
}

/* Factor S = gamma^2 I - gamma Jv - Jq for gamma = mr and gamma = mc (the two iteration
 * matrices' Schur complements): 0, or -1 when one is singular. */
static int band_factor(cdyn_band_t *b, double mr, double complex mc)
{
    const int n = b->n, hb = b->hb, wj = b->wj, wlu = b->wlu;
    const double cr = creal(mc), ci = cimag(mc);
    const double c2r = cr * cr - ci * ci, c2i = 2.0 * cr * ci;   /* mc^2 */
    for (int i = 0; i < n; i++) {
        double *lr = b->LUr + (size_t)i * wlu;
        double complex *lc = b->LUc + (size_t)i * wlu;
        const double *jq = b->Jq + (size_t)i * wj, *jv = b->Jv + (size_t)i * wj;
        for (int s = 0; s < wj; s++) {
            lr[s] = -mr * jv[s] - jq[s];
            CRE(lc[s]) = -cr * jv[s] - jq[s];
            CIM(lc[s]) = -ci * jv[s];
        }
        for (int s = wj; s < wlu; s++) { lr[s] = 0.0; lc[s] = 0.0; }
        lr[hb] += mr * mr;
        CRE(lc[hb]) += c2r;
        CIM(lc[hb]) += c2i;
    }
    b->gamma_r = mr;
    b->gamma_c = mc;
    if (band_lu_real(n, hb, hb, b->LUr, b->pivr)) return -1;
    return band_lu_complex(n, hb, hb, b->LUc, b->pivc);
}

/* x = [r1; r2] (2n, the state's order) := (gamma_r I - J)^-1 x, by the Schur complement. */
static void band_solve_real(cdyn_band_t *b, double *x)
{
    const int n = b->n, hb = b->hb, wj = b->wj;
    const double g = b->gamma_r;
    for (int i = 0; i < n; i++) {
        const double *jv = b->Jv + (size_t)i * wj;
        double s = x[n + i] + g * x[i];
        const int j0 = i - hb > 0 ? i - hb : 0, j1 = i + hb < n - 1 ? i + hb : n - 1;
        for (int j = j0; j <= j1; j++) s -= jv[j - i + hb] * x[j];
        b->tr[i] = s;
    }
    band_lu_real_solve(n, hb, hb, b->LUr, b->pivr, b->tr);
    for (int i = 0; i < n; i++) {
        const double r1 = x[i];
        x[i] = b->tr[i];
        x[n + i] = g * b->tr[i] - r1;
    }
}

static void band_solve_complex(cdyn_band_t *b, double complex *x)
{
    const int n = b->n, hb = b->hb, wj = b->wj;
    const double gr = creal(b->gamma_c), gi = cimag(b->gamma_c);
    for (int i = 0; i < n; i++) {
        const double *jv = b->Jv + (size_t)i * wj;
        double sr = CRE(x[n + i]) + gr * CRE(x[i]) - gi * CIM(x[i]);
        double si = CIM(x[n + i]) + gr * CIM(x[i]) + gi * CRE(x[i]);
        const int j0 = i - hb > 0 ? i - hb : 0, j1 = i + hb < n - 1 ? i + hb : n - 1;
        for (int j = j0; j <= j1; j++) {
            sr -= jv[j - i + hb] * CRE(x[j]);
            si -= jv[j - i + hb] * CIM(x[j]);
        }
        CRE(b->tc[i]) = sr;
        CIM(b->tc[i]) = si;
    }
    band_lu_complex_solve(n, hb, hb, b->LUc, b->pivc, b->tc);
    for (int i = 0; i < n; i++) {
        const double r1r = CRE(x[i]), r1i = CIM(x[i]);
        const double ar = CRE(b->tc[i]), ai = CIM(b->tc[i]);
        CRE(x[i]) = ar; CIM(x[i]) = ai;
        CRE(x[n + i]) = gr * ar - gi * ai - r1r;
        CIM(x[n + i]) = gr * ai + gi * ar - r1i;
    }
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
