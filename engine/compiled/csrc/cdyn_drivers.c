/* cdyn compiled backend: the drivers library, one translation unit for every model.
 *
 * DOP853, RK45 and Radau IIA, Eq. (5) with its Cholesky and Jacobi-SVD solves, the
 * constraint-velocity and projection formulations and the rank-calibrated solve, in the
 * order each file uses the ones before it. Compiled once: at install time by setup.py (an
 * optional extension loaded with ctypes, not imported), else by
 * engine/compiled/drivers.py into the cache. Every model-dependent size and function comes
 * in at run time as the model's descriptor (cdyn_model.h), which each exported function
 * takes as its first argument (cdyn_radau5 through its workspace).
 *
 * CDYN_DRIVERS_DIGEST is the SHA-256 of these sources and their flags
 * (engine/compiled/sources.py), defined on the compiler's command line: Python loads a
 * library only when the digest it reports is that of the sources on disk.
 */

#include "cdyn_model.h"
#include "dop853_tables.c"
#include "uk_dop853.c"
#include "uk_radau5.c"
#include "uk_cvel.c"
#include "uk_project.c"
#include "uk_rank.c"
#include "uk_rk45.c"

#ifndef CDYN_DRIVERS_DIGEST
#define CDYN_DRIVERS_DIGEST "unknown"
#endif

/* The digest this library was compiled with (see above). */
const char *cdyn_drivers_digest(void) { return CDYN_DRIVERS_DIGEST; }
