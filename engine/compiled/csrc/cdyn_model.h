/* cdyn compiled backend: the model descriptor, the one interface between a model's
 * generated library and the drivers (cdyn_drivers.c and the files it includes).
 *
 * The drivers are compiled once (at install time, else once into the cache): they take
 * every size and every model function from a descriptor at run time. A model's generated
 * source (engine/compiled/codegen.py) starts with this header, defines its functions
 * (static, except the three that Python calls directly) and exports
 * cdyn_model_descriptor(), which returns its filled descriptor. Every output entry that is
 * structurally zero is never written by a model function: the drivers zero their work
 * arrays once, at allocation.
 */
#ifndef CDYN_MODEL_H
#define CDYN_MODEL_H

/* Bump when the descriptor's layout or meaning changes: a model library of another
 * version is refused (cdyn_sizes), never called. */
#define CDYN_MODEL_ABI 6

/* terms(t, q, qd, p, M, Q, A, b): M n*n row-major (mass 2) or its diagonal (mass 1; not
 * written for mass 0), Q (n), A, b (m). A is packed when the descriptor's a_packed is 1
 * (a_size values: structural nonzero e of the nz_row/nz_col list at A[a_slot[e]]), else
 * m*n row-major (a_packed 0: the dense-mass models, whose path is dense anyway). */
typedef void (*cdyn_terms_fn)(double t, const double *q, const double *qd, const double *p,
                              double *M, double *Q, double *A, double *b);
/* Two outputs, e.g. constraints(t, q, qd, p, phi (h), g = [phi_dot; psi] (m)). */
typedef void (*cdyn_pair_fn)(double t, const double *q, const double *qd, const double *p,
                             double *out1, double *out2);
/* One output, e.g. invariants(t, q, qd, p, out (ninv)). */
typedef void (*cdyn_vec_fn)(double t, const double *q, const double *qd, const double *p,
                            double *out);
/* The derivatives of the KKT rows of Eq. (5) at (w, mu) = (q_ddot, lam), for the forward
 * sensitivities (engine/compiled/sens_codegen.py): out ((n + m) x (2n + np), row-major),
 * columns by q, q_dot, then every parameter, rows
 *     d(Q - M w + A^T mu)    (n rows),      d(b - A w)    (m rows; b uncorrected). */
typedef void (*cdyn_sens_fn)(double t, const double *q, const double *qd, const double *p,
                             const double *w, const double *mu, double *out);

/* The functions of a sensitivity library (a model library generated with them, exported as
 * cdyn_sens_model_descriptor()); the drivers' uk_sens.c attaches them, the targets' count
 * and dp/d(targets) to a copy of the model's descriptor for one run (cdyn_sens_attach). */
typedef struct {
    int abi;                  /* CDYN_MODEL_ABI */
    int n, m, h, np;
    cdyn_sens_fn kkt;         /* see cdyn_sens_fn */
    /* out = [phi_q (h*n), phi_p (h*np), g_q (m*n), g_q_dot (m*n), g_p (m*np)], each
     * row-major, g = [phi_dot; psi] */
    cdyn_vec_fn constraint_derivatives;
} cdyn_sens_model_t;

struct cdyn_sens;  /* a run's sensitivity settings and scratch (uk_sens.c) */

typedef struct {
    int abi;               /* CDYN_MODEL_ABI of the header the model was generated with */
    int n, m, h;           /* coordinates, constraints, holonomic constraints */
    int np, ninv;          /* parameters, invariants */
    int mass;              /* 0 identity, 1 diagonal, 2 dense */
    int nw;                /* 1 when the energy balance is kept: the state ends with W */
    int nnz;               /* structural nonzeros of A, column by column: */
    const int *nz_row, *nz_col;
    const int *k_first;    /* first row k <= i of A M^-1 A^T sharing a column with row i */
    int a_packed;          /* 1: terms writes A packed (a_size values), 0: m*n row-major */
    int a_size;            /* the packed A's length (>= nnz; unused slots stay zero) */
    const int *a_slot;     /* nonzero e's slot in the packed A (nnz; identity for codegen's
                            * column-by-column order, row-major template slots for a
                            * family) */
    cdyn_terms_fn terms;
    cdyn_pair_fn constraints;       /* phi (h), g (m) */
    cdyn_vec_fn invariants;         /* out (ninv) */
    cdyn_vec_fn energy_terms;       /* out = [E, w0], dW/dt = w0 + (M q_dot) . q_ddot */
    cdyn_pair_fn position_jac;      /* phi (h), Phi_q (h*n) */
    cdyn_pair_fn velocity_jac;      /* g (m), dg/dq_dot (m*n) */
    cdyn_vec_fn term_derivatives;   /* the derivatives of M, Q, A, b, or NULL */
    cdyn_pair_fn acc_jac;           /* d q_ddot/d q, d q_ddot/d q_dot (n*n each), or NULL */
    int nev;                        /* the spec's events (0: none, events is never called) */
    cdyn_vec_fn events;             /* out (nev): the event functions g(t, q, q_dot) */
    int acc_band1;                  /* 1 + b when q_ddot_i depends on q_j, q_dot_j only for
                                     * |i - j| <= b (m = 0, diagonal mass; Radau's banded
                                     * Newton solve, uk_banded.c); 0: not known */
    /* A library of one active set of unilateral rows (engine/compiled/contact_codegen.py):
     * event rel_event[j] is the contact force (multiplier) of A's row rel_row[j], computed
     * by the drivers (uk_unilateral.c), j < nrel; 0 and NULL in every other library. */
    int nrel;
    const int *rel_event, *rel_row;
    /* forward sensitivities (set only on the copy cdyn_sens_attach makes; a generated
     * descriptor leaves them 0 / NULL): the state ends with S / sigma, 2 n k entries */
    int ns;
    struct cdyn_sens *sens;
} cdyn_model_t;

#endif
