/* cdyn compiled backend: the spec's events, located on a driver's dense output.
 *
 * Included by cdyn_drivers.c after uk_dop853.c (the workspace) and before uk_explicit.c
 * and the drivers. The rule is the Python backend's (engine/integrate/events.py,
 * EventLocator): after each accepted step the model's event functions (the descriptor's
 * `events`, nev of them) are evaluated at the step's two ends (its exact states) and at
 * EVENT_PROBES_PER_STEP points of the step's interpolant in between, so that two crossings
 * inside one step are both seen; each sub-interval whose ends show a crossing in the
 * event's direction is narrowed by Brent's method on the interpolant (scipy's brentq,
 * ported below) to a few ulps of t. A step is never shortened to land on an event: the
 * step sequence is that of a run without events, and a model without events (nev = 0)
 * runs none of this code.
 *
 * A crossing is rising when g < 0 at the left end and g >= 0 at the right one, falling
 * when g > 0 then g <= 0 (a zero exactly at a step's end belongs to that step; NaN is
 * never a crossing). The events of a step are recorded in time order (ties in the spec's
 * order) into the caller's buffer: time, index and [q, q_dot] at the event (the step's end
 * state when the event is there, else the interpolant's). An event whose action is not
 * CDYN_EVENT_RECORD ends the step there: the later events of the step are not recorded
 * and the driver returns ST_EVENT_STOP with the run at the event's time (a stop event
 * today; a kind that acts on the state there, as an impact, is the caller's to apply).
 */

#include <float.h>

/* events.py's PROBES_PER_STEP: interior points of each step probed for crossings. */
#define EVENT_PROBES_PER_STEP 4

/* The interpolant of one driver's accepted step: ys (ny) at ts strictly inside it;
 * status (DOP853 evaluates its extra stages the first time). */
typedef int (*sample_fn)(void *step, double ts, double *ys);

/* Brent's relative tolerance on t (scipy's smallest allowed, 4 ulps) and its absolute
 * one as a fraction of the probed interval (events.py's ROOT_RTOL, ROOT_XTOL_OF_STEP). */
#define EVENT_ROOT_RTOL (4 * DBL_EPSILON)
#define EVENT_ROOT_XTOL_OF_INTERVAL (4 * DBL_EPSILON)
/* scipy's brentq default maxiter. */
#define EVENT_ROOT_MAXITER 100
/* The most events one step can record: every event in every probed interval. */
#define EVENTS_PER_STEP(nev) ((nev) * (EVENT_PROBES_PER_STEP + 1))

/* The event location of one driver call (events_new; NULL for a model without events). */
typedef struct {
    cdyn_ws_t *ws;
    cdyn_run_t *run;
    const cdyn_explicit_args_t *a;
    const double *p;
    int nev, n, ny;
    double *g;        /* (EVENT_PROBES_PER_STEP + 2) x nev: the values at the probes */
    double *ts;       /* EVENT_PROBES_PER_STEP + 2 probe times */
    double *g_root;   /* nev: the values at one point of the root finder */
    double *ys;       /* ny: a state of the interpolant */
    double *full;     /* 2n + nw: constraint-velocity's full state */
    double *y_stop;   /* ny: the state at a stop */
    double *found_t;  /* EVENTS_PER_STEP(nev): the crossings of one step */
    int *found_i;
    unilateral_t *uni; /* the release functions of an active set's library, or NULL */
} events_t;

static void events_free(events_t *e)
{
    if (!e) return;
    free(e->g); free(e->ts); free(e->g_root); free(e->ys); free(e->full); free(e->y_stop);
    free(e->found_t); free(e->found_i);
    unilateral_free(e->uni);
    free(e);
}

/* The events of a call of model md with state size ny, or NULL (no events, or *status =
 * ST_NO_MEMORY when an allocation failed). */
static events_t *events_new(cdyn_ws_t *ws, cdyn_run_t *run, const cdyn_explicit_args_t *a,
                            int ny, int *status)
{
    const cdyn_model_t *md = ws->md;
    *status = 0;
    if (md->nev <= 0) return NULL;
    events_t *e = calloc(1, sizeof(events_t));
    if (!e) { *status = ST_NO_MEMORY; return NULL; }
    const size_t d = sizeof(double), nev = md->nev, per_step = EVENTS_PER_STEP(nev);
    e->ws = ws; e->run = run; e->a = a; e->p = a->p;
    e->nev = md->nev; e->n = md->n; e->ny = ny;
    e->g = malloc(d * (EVENT_PROBES_PER_STEP + 2) * nev);
    e->ts = malloc(d * (EVENT_PROBES_PER_STEP + 2));
    e->g_root = malloc(d * nev);
    e->ys = malloc(d * CDYN_NY(md));
    e->full = malloc(d * CDYN_NY(md));
    e->y_stop = malloc(d * CDYN_NY(md));
    e->found_t = malloc(d * per_step);
    e->found_i = malloc(sizeof(int) * per_step);
    if (!e->g || !e->ts || !e->g_root || !e->ys || !e->full || !e->y_stop ||
            !e->found_t || !e->found_i) {
        events_free(e);
        *status = ST_NO_MEMORY;
        return NULL;
    }
    e->uni = unilateral_new(md, status);
    if (*status) {
        events_free(e);
        return NULL;
    }
    return e;
}

/* Whether the next step's events may not fit the buffer (the driver pauses first). */
static int events_buffer_low(const events_t *e)
{
    return e && e->run->ev_capacity - e->run->n_events < EVENTS_PER_STEP(e->nev);
}

/* [q, q_dot] represented by the driver's state y at t: y itself, or constraint-velocity's
 * full state (into e->full); NULL when its dependent velocities cannot be solved. */
static const double *event_state(events_t *e, double t, const double *y)
{
    if (e->run->formulation != CDYN_FORMULATION_CONSTRAINT_VELOCITY) return y;
    return cv_full_state(e->ws, e->run, t, y, e->p, e->full) ? NULL : e->full;
}

/* The nev event functions at the driver's state y at t, into g (NaN where the state has
 * no [q, q_dot]: no crossing is ever seen there). */
static void event_values(events_t *e, double t, const double *y, double *g)
{
    const double *s = event_state(e, t, y);
    if (!s) {
        for (int i = 0; i < e->nev; i++) g[i] = NAN;
        return;
    }
    e->ws->md->events(t, s, s + e->n, e->p, g);
    if (e->uni) unilateral_release(e->uni, e->ws, e->run, t, s, s + e->n, e->p, g);
}

/* events.py's crosses(): g from left to right is a crossing in direction dir. */
static int event_crosses(int dir, double left, double right)
{
    const int rising = left < 0 && 0 <= right, falling = left > 0 && 0 >= right;
    if (dir == CDYN_EVENT_RISING) return rising;
    if (dir == CDYN_EVENT_FALLING) return falling;
    return rising || falling;
}

/* Event i on the interpolant at s (the ends' values are the exact states' ga, gb). */
typedef struct {
    events_t *e;
    int i;
    sample_fn interpolate;
    void *step;
    double a, b, ga, gb;
    int status;
} event_root_t;

static double event_root_g(event_root_t *r, double s)
{
    if (s == r->a) return r->ga;
    if (s == r->b) return r->gb;
    events_t *e = r->e;
    int st = r->interpolate(r->step, s, e->ys);
    if (st) { r->status = st; return NAN; }
    event_values(e, s, e->ys, e->g_root);
    return e->g_root[r->i];
}

/* scipy's brentq (scipy/optimize/Zeros/brentq.c, the same steps and tests) for the zero
 * of event r->i in [a, b], whose ends bracket it. */
static double event_brentq(event_root_t *r, double xa, double xb, double xtol, double rtol)
{
    double xpre = xa, xcur = xb, xblk = 0.0, fblk = 0.0, spre = 0.0, scur = 0.0;
    double fpre = event_root_g(r, xpre), fcur = event_root_g(r, xcur);
    if (fpre == 0) return xpre;
    if (fcur == 0) return xcur;
    for (int k = 0; k < EVENT_ROOT_MAXITER; k++) {
        if (fpre != 0 && fcur != 0 && (signbit(fpre) != signbit(fcur))) {
            xblk = xpre; fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (fabs(fblk) < fabs(fcur)) {
            xpre = xcur; xcur = xblk; xblk = xpre;
            fpre = fcur; fcur = fblk; fblk = fpre;
        }
        double delta = (xtol + rtol * fabs(xcur)) / 2;
        double sbis = (xblk - xcur) / 2;
        if (fcur == 0 || fabs(sbis) < delta) return xcur;
        if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
            double stry;
            if (xpre == xblk) {  /* interpolate */
                stry = -fcur * (xcur - xpre) / (fcur - fpre);
            } else {  /* extrapolate */
                double dpre = (fpre - fcur) / (xpre - xcur);
                double dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            if (2 * fabs(stry) < fmin(fabs(spre), 3 * fabs(sbis) - delta)) {  /* accept */
                spre = scur; scur = stry;
            } else {  /* bisect */
                spre = sbis; scur = sbis;
            }
        } else {  /* bisect */
            spre = sbis; scur = sbis;
        }
        xpre = xcur; fpre = fcur;
        if (fabs(scur) > delta) xcur += scur;
        else xcur += (sbis > 0 ? delta : -delta);
        fcur = event_root_g(r, xcur);
        if (r->status) return xcur;
    }
    return xcur;
}

/* The step's start: the event functions at (t, y) into a->ev_g, once per integration
 * (run->have_g; later steps start from the last step's end values). */
static void events_start(events_t *e, double t, const double *y)
{
    if (!e || e->run->have_g) return;
    event_values(e, t, y, e->a->ev_g);
    e->run->have_g = 1;
}

/* The events of the accepted step from t (values in a->ev_g) to t_new, whose end state is
 * y_right (ny; before any correction of the formulation, as the Python driver: a
 * projection that moves g across zero then neither repeats nor hides the crossing),
 * interpolated by interpolate(step, s, ys) inside. Records them (see the file's comment);
 * the right end's values become the next step's start. 0; ST_EVENT_STOP with *t_stop and
 * e->y_stop (ny) the stop's time and state; or the interpolant's failing status. */
static int events_step(events_t *e, double t, double t_new, const double *y_right,
                       sample_fn interpolate, void *step, double *t_stop)
{
    cdyn_run_t *run = e->run;
    const cdyn_explicit_args_t *a = e->a;
    const int nev = e->nev, last = EVENT_PROBES_PER_STEP + 1, ny = e->ny, n = e->n;
    double *g = e->g, *ts = e->ts;
    int st;
    ts[0] = t;
    memcpy(g, a->ev_g, sizeof(double) * nev);
    for (int j = 1; j < last; j++) {
        ts[j] = t + (t_new - t) * j / (double)(EVENT_PROBES_PER_STEP + 1);
        if ((st = interpolate(step, ts[j], e->ys))) return st;
        event_values(e, ts[j], e->ys, g + j * nev);
    }
    ts[last] = t_new;
    event_values(e, t_new, y_right, g + last * nev);
    memcpy(a->ev_g, g + last * nev, sizeof(double) * nev);
    /* the crossings, each narrowed on its interval */
    int count = 0;
    for (int i = 0; i < nev; i++) {
        for (int j = 0; j < last; j++) {
            double gl = g[j * nev + i], gr = g[(j + 1) * nev + i];
            if (!event_crosses(a->ev_direction[i], gl, gr)) continue;
            double te = ts[j + 1];  /* a zero at the right end is that end */
            if (gr != 0) {
                event_root_t r = {.e = e, .i = i, .interpolate = interpolate, .step = step,
                                  .a = ts[j], .b = ts[j + 1], .ga = gl, .gb = gr,
                                  .status = 0};
                te = event_brentq(&r, r.a, r.b,
                                  EVENT_ROOT_XTOL_OF_INTERVAL * (r.b - r.a) + DBL_MIN,
                                  EVENT_ROOT_RTOL);
                if (r.status) return r.status;
            }
            e->found_t[count] = te;
            e->found_i[count] = i;
            count++;
        }
    }
    /* time order, ties in the spec's order (insertion sort: a handful per step) */
    for (int k = 1; k < count; k++) {
        double tk = e->found_t[k];
        int ik = e->found_i[k], j = k - 1;
        while (j >= 0 &&
               (e->found_t[j] > tk || (e->found_t[j] == tk && e->found_i[j] > ik))) {
            e->found_t[j + 1] = e->found_t[j];
            e->found_i[j + 1] = e->found_i[j];
            j--;
        }
        e->found_t[j + 1] = tk;
        e->found_i[j + 1] = ik;
    }
    for (int k = 0; k < count; k++) {
        double te = e->found_t[k];
        int i = e->found_i[k];
        if (te == t_new) {
            memcpy(e->y_stop, y_right, sizeof(double) * ny);
        } else if ((st = interpolate(step, te, e->y_stop))) {
            return st;
        }
        const double *s = event_state(e, te, e->y_stop);
        long row = run->n_events++;
        a->ev_t[row] = te;
        a->ev_index[row] = i;
        for (int c = 0; c < 2 * n; c++) a->ev_state[row * 2 * n + c] = s ? s[c] : NAN;
        if (a->ev_action[i] != CDYN_EVENT_RECORD) {
            *t_stop = te;
            return ST_EVENT_STOP;
        }
    }
    return 0;
}
