"""C source of a templated family: loops over the index, with N read at run time.

The generated library has the same functions as :mod:`.codegen`'s (terms, constraints,
invariants, energy terms, the position and velocity Jacobians, called by the drivers
through the descriptor of ``csrc/cdyn_model.h``), but each is one loop per template over
its index range (``for (long i = lo; i <= hi; ++i)``), the template's outputs cse'd once
(:class:`~cdyn.engine.model.family_template.FamilyTemplate`), and N read from the
parameter vector (``p[size_position]``: N is a parameter). Its size-dependent descriptor
(n = F N, m, np, A's nonzero pattern column by column, ``k_first`` and ``a_slot``, where
terms writes each nonzero of the packed A) is made at run time
by ``cdyn_family_descriptor(N)`` (one allocation per N, kept for the process), so the
source, its compilation and its cache key do not depend on N: one library serves every N.
``cdyn_family_size_index()`` says which parameter is N; ``cdyn_model_descriptor()``
returns NULL (a family library has no descriptor without N).
"""

from __future__ import annotations

import sympy as sp

from cdyn.engine.compiled import sources
from cdyn.engine.compiled.codegen import _NOT_SUPPORTED_MARK, _Printer
from cdyn.engine.compiled.constants import Unsupported
from cdyn.engine.model.family_template import FamilyTemplate, Member

_SIGNATURE = "double t, const double *q, const double *qd, const double *p"


def _local(member: Member) -> str:
    """The C local that holds ``member``'s value in a loop body."""
    sign = "m" if member.offset < 0 else "p"
    return f"{'v' if member.velocity else 'q'}{member.family}_{sign}{abs(member.offset)}"


def _column_local(member: Member) -> str:
    return f"c{member.family}_{'m' if member.offset < 0 else 'p'}{abs(member.offset)}"


class FamilySource:
    """The C source of one templated family (see the module docstring)."""

    def __init__(self, template: FamilyTemplate):
        self.template = template
        names = {template.t: "t", template.index: "((double)i)"}
        for k, sym in enumerate(template.p_symbols):
            names[sym] = f"p[{k}]"
        self.base_names = names

    def _printer(self, members) -> _Printer:
        names = dict(self.base_names)
        for m in members:
            names[self.template.symbol(m)] = _local(m)
        return _Printer(names)

    def _gather(self, members) -> list[str]:
        """Loop-body lines that load each member (and its column and inside flag)."""
        T, lines, seen = self.template, [], set()
        for m in members:
            pos = Member(m.family, m.offset, False)
            if pos not in seen:
                seen.add(pos)
                c = _column_local(pos)
                wrap = f"wrap(i + ({m.offset}), N)" if T.periodic else f"i + ({m.offset})"
                lines += [f"        const long j{c} = {wrap};",
                          f"        const int in{c} = j{c} >= 1 && j{c} <= N;",
                          f"        const long {c} = in{c} ? (j{c} - 1) * F + {m.family} : 0;"]
            c = _column_local(pos)
            if m.velocity:
                lines.append(f"        const double {_local(m)} = in{c} ? qd[{c}] : 0.0;")
            else:
                lines.append(f"        const double {_local(m)} = in{c} ? q[{c}] : "
                             f"boundary({m.family}, j{c}, p);")
        return lines

    def _loop(self, lo: str, hi: str, outputs: list[tuple[str, sp.Expr]],
              extra: list[str] = (), guard: dict | None = None) -> list[str]:
        """One loop over i = lo..hi writing ``outputs`` (target, expression); ``guard``
        maps a target to the member whose inside flag it needs (a Jacobian entry)."""
        T = self.template
        members = sorted({m for _, e in outputs for m in T.members_in(sp.sympify(e))}
                         | set((guard or {}).values()))
        printer = self._printer(members)
        exprs = [sp.sympify(e) for _, e in outputs]
        allowed = set(self.base_names) | {T.symbol(m) for m in members}
        for e in exprs:
            if e.free_symbols - allowed:
                raise Unsupported(f"symbols {sorted(map(str, e.free_symbols - allowed))} "
                                  "have no value in generated code")
        body = [f"    for (long i = {lo}; i <= {hi}; ++i) {{"] + self._gather(members)
        body += [f"        {x}" for x in extra]
        replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("cse_"),
                                       order="none")
        for sym, value in replacements:
            body.append(f"        const double {sym} = {printer.doprint(value)};")
        for (target, _), value in zip(outputs, reduced, strict=True):
            member = (guard or {}).get(target)
            op = "+=" if member is not None else "="
            line = f"{target} {op} {printer.doprint(value)};"
            if member is not None:
                line = f"if (in{_column_local(member)}) {line}"
            body.append(f"        {line}")
        body.append("    }")
        text = "\n".join(body)
        if _NOT_SUPPORTED_MARK.search(text) or getattr(printer, "_not_supported", ()):
            raise Unsupported("a template has no C translation")
        return body

    def _end(self, end) -> str:
        return f"({end[0]}L * N + ({end[1]}L))"

    def _row_loops(self, phi: str | None, second: str | None, jac: str | None,
                   which: str) -> list[str]:
        """Loops over every holonomic template: phi[row], second[row] (``which`` of
        phi_dot, b) and the Jacobian row jac[row * n + column]."""
        out = ["    long start = 0;"]
        for k, r in enumerate(self.template.rows):
            lo, hi = self._end(r.lo), self._end(r.hi)
            row = f"(start + i - {lo})"
            outputs, guard, extra = [], {}, []
            if phi:
                outputs.append((f"{phi}[{row}]", r.expr))
            if second:
                outputs.append((f"{second}[{row}]", r.phi_dot if which == "phi_dot" else r.b))
            if jac:
                # zeroed first: two members at one column (a small periodic family) add up
                members = list(r.jac)
                for t, (m, d) in enumerate(r.jac.items()):
                    c = _column_local(m)
                    if jac == "A":
                        # packed: row-major slots, CDYN_A_PER_ROW per row; an entry at the
                        # column of an earlier one of its row shares that one's slot (the
                        # descriptor's a_slot names the same slots, _DESCRIPTOR)
                        slot = f"a_slot{t}"
                        extra.append(f"long {slot} = {row} * CDYN_A_PER_ROW + {t};")
                        for u in reversed(range(t)):
                            cu = _column_local(members[u])
                            extra.append(f"if (in{cu} && {cu} == {c}) "
                                         f"{slot} = {row} * CDYN_A_PER_ROW + {u};")
                        target = f"{jac}[{slot}]"
                    else:
                        target = f"{jac}[{row} * n + {c}]"
                    extra.append(f"if (in{c}) {target} = 0.0;")
                    outputs.append((target, d))
                    guard[target] = m
            out += [f"    /* holonomic template {k} */"]
            out += self._loop(lo, hi, outputs, extra, guard)
            out.append(f"    start += {hi} - {lo} + 1;")
        out.append("    (void)start;")
        return out

    def per_row(self) -> int:
        """The packed A's slots per row: the most Jacobian entries of one row template."""
        return max([len(r.jac) for r in self.template.rows] + [1])

    def _function(self, name: str, signature: str, body: list[str], export=False) -> str:
        T = self.template
        head = [f"{'' if export else 'static '}void {name}({signature})", "{",
                "    (void)t; (void)q; (void)qd; (void)p;",
                f"    const long N = (long)lround(p[{T.size_position}]);",
                "    const long n = F * N; (void)n;"]
        return "\n".join(head + body + ["}"])

    def invariant_gradient(self) -> list[str] | None:
        """The body of ``cdyn_invariant_gradient``: G (ninv x 2n, row-major; y = (q,
        q_dot)) = dI_k/dy, each invariant's summand differentiated by each of its members
        and added at that member's column for every i inside 1..N (a boundary value is no
        coordinate). None without invariants, or when a derivative has no C translation
        (the scales then take forward differences)."""
        T = self.template
        if not T.invariants:
            return None
        body = [f"    for (long e = 0; e < {len(T.invariants)}L * 2 * n; ++e) G[e] = 0.0;"]
        try:
            for k, (_, e) in enumerate(T.invariants):
                outputs, guard = [], {}
                for m in T.members_in(e.expr):
                    d = sp.diff(e.expr, T.symbol(m))
                    if d == 0:
                        continue
                    target = (f"G[{k}L * 2 * n + {'n + ' if m.velocity else ''}"
                              f"{_column_local(m)}]")
                    outputs.append((target, d))
                    guard[target] = m
                if outputs:
                    body += [f"    /* invariant {k} */"] + self._loop("1", "N", outputs,
                                                                     guard=guard)
        except Unsupported:
            return None
        return body

    def acc_band1(self) -> int:
        """The descriptor's ``acc_band1``: 1 + b, where q_ddot_i depends on q_j and q_dot_j
        only for |i - j| <= b, or 0 when not known to be banded.

        Known without constraints on a non-periodic index: the mass is the identity (the
        template path has no other), so q_ddot = Q, and force template f of mass i names
        coordinate (i - 1 + offset) F + family for each of its members: |offset F + family
        - f| bounds the distance. A constraint couples every coordinate through
        (A M^-1 A^T)^-1, and a periodic index couples the first mass to the last.
        """
        T = self.template
        if T.rows or T.periodic:
            return 0
        F = len(T.families)
        b = 0
        for f, e in enumerate(T.forces):
            if e is None:
                continue
            for m in T.members_in(sp.sympify(e.expr)):
                b = max(b, abs(m.offset * F + m.family - f))
        return 1 + b

    def generate(self, drivers_digest: str) -> str:
        """The family's C source; the library reports ``drivers_digest``."""
        T = self.template
        header = (sources.CSRC / sources.MODEL_HEADER).read_text()
        force_outputs = []
        for f, e in enumerate(T.forces):
            force_outputs.append((f"Q[(i - 1) * F + {f}]", sp.S.Zero if e is None else e.expr))
        terms = self._loop("1", "N", force_outputs) + self._row_loops(None, "b", "A", "b")
        constraints = self._row_loops("phi", "g", None, "phi_dot")
        position = self._row_loops("phi", None, "PJ", "")
        velocity = self._row_loops(None, "g", "J", "phi_dot")
        invariants = []
        for k, (_, e) in enumerate(T.invariants):
            invariants += [f"    double sum{k} = 0.0;"]
            invariants += self._loop("1", "N", [(f"sum{k}", e.expr)])
            invariants[-2] = invariants[-2].replace(f"sum{k} =", f"sum{k} +=", 1)
            invariants.append(f"    out[{k}] = sum{k};")
        gradient = self.invariant_gradient()
        boundary = ["static double boundary(int f, long j, const double *p)", "{",
                    "    (void)f; (void)j; (void)p;",
                    f"    const long N = (long)lround(p[{T.size_position}]); (void)N;"]
        printer = _Printer(self.base_names)
        for (f, j), value in sorted(T.boundary.items()):
            boundary.append(f"    if (f == {f} && j == {j}) return {printer.doprint(value)};")
        for (f, k), value in sorted(T.boundary_end.items()):
            boundary.append(f"    if (f == {f} && j == N + {k}) return "
                            f"{printer.doprint(value)};")
        boundary += ["    return NAN;  /* the expansion refuses such a spec: never reached */",
                     "}"]
        rows_nz = []
        for r in T.rows:
            lo, hi = self._end(r.lo), self._end(r.hi)
            cols = []
            for t, m in enumerate(r.jac):
                j = f"wrap(i + ({m.offset}), N)" if T.periodic else f"i + ({m.offset})"
                cols.append(f"        {{ long j = {j}; in[{t}] = j >= 1 && j <= N; "
                            f"cc[{t}] = in[{t}] ? (j - 1) * F + {m.family} : 0; }}")
            rows_nz += [f"    for (long i = {lo}; i <= {hi}; ++i) {{",
                        f"        long cc[{max(1, len(r.jac))}]; int in[{max(1, len(r.jac))}];",
                        *cols,
                        f"        for (int t = 0; t < {len(r.jac)}; ++t) {{",
                        "            if (!in[t]) continue;",
                        "            long s = t;",
                        "            for (int u = t - 1; u >= 0; --u)",
                        "                if (in[u] && cc[u] == cc[t]) s = u;",
                        f"            const long row = start + i - {lo};",
                        "            nz[3 * k] = row; nz[3 * k + 1] = cc[t];",
                        "            nz[3 * k + 2] = row * CDYN_A_PER_ROW + s; ++k;",
                        "        }", "    }",
                        f"    start += {hi} - {lo} + 1;"]
        per_row = self.per_row()
        rows_count = " + ".join(f"({self._end(r.hi)} - {self._end(r.lo)} + 1)"
                                for r in T.rows) or "0"
        n_scalar, n_indexed = len(T.p_symbols), T.indexed_parameters
        source = [
            "/* generated by cdyn.engine.compiled.family_codegen; do not edit */",
            "#include <math.h>", "#include <stddef.h>", "#include <stdlib.h>",
            "#ifndef M_PI\n#define M_PI 3.14159265358979323846\n#endif",
            header,
            f"#define F {len(T.families)}L",
            f"#define CDYN_A_PER_ROW {self.per_row()}L",
            "static long wrap(long j, long N) { return ((j - 1) % N + N) % N + 1; }",
            "\n".join(boundary),
            self._function("cdyn_terms", _SIGNATURE + ", double *M, double *Q, double *A, "
                           "double *b", ["    (void)M;"] + terms),
            self._function("cdyn_constraints", _SIGNATURE + ", double *phi, double *g",
                           constraints),
            self._function("cdyn_invariants", _SIGNATURE + ", double *out", invariants),
            self._function("cdyn_energy_terms", _SIGNATURE + ", double *out",
                           ["    (void)out;"]),
            self._function("cdyn_position_jac", _SIGNATURE + ", double *phi, double *PJ",
                           position, export=True),
            self._function("cdyn_velocity_jac", _SIGNATURE + ", double *g, double *J",
                           velocity, export=True),
            *([self._function("cdyn_invariant_gradient", _SIGNATURE + ", double *G",
                              gradient, export=True)] if gradient is not None else []),
            _DESCRIPTOR.format(rows_count=rows_count, per_row=per_row,
                               rows_nz="\n".join(rows_nz), n_scalar=n_scalar,
                               n_indexed=n_indexed, ninv=len(T.invariants),
                               size_index=T.size_position, acc_band1=self.acc_band1()),
            "/* the drivers library this model was generated for (its digest) */",
            f'const char *cdyn_model_drivers_digest(void) {{ return "{drivers_digest}"; }}',
        ]
        return "\n".join(source) + "\n"


#: The run-time descriptor: sizes and A's nonzero pattern for one N (column by column,
#: rows ascending in a column, as codegen's static one), k_first[r], the first row
#: k <= r of A M^-1 A^T sharing a column with row r, and a_slot[e], nonzero e's slot in
#: the packed A terms writes (row r's template entry t at r * CDYN_A_PER_ROW + t, or the
#: slot of the row's first entry at the same column).
_DESCRIPTOR = """\
static int by_column(const void *a, const void *b)
{{
    const long *x = a, *y = b;
    if (x[1] != y[1]) return x[1] < y[1] ? -1 : 1;
    return x[0] < y[0] ? -1 : (x[0] > y[0]);
}}
long cdyn_family_size_index(void) {{ return {size_index}; }}
const cdyn_model_t *cdyn_model_descriptor(void) {{ return NULL; }}
const cdyn_model_t *cdyn_family_descriptor(long N)
{{
    if (N < 1) return NULL;
    const long m = {rows_count};
    long *nz = malloc(sizeof(long) * 3 * (size_t)(m * {per_row} + 1));
    cdyn_model_t *md = calloc(1, sizeof(cdyn_model_t));
    int *row = malloc(sizeof(int) * (size_t)(m * {per_row} + 1));
    int *col = malloc(sizeof(int) * (size_t)(m * {per_row} + 1));
    int *slot = malloc(sizeof(int) * (size_t)(m * {per_row} + 1));
    int *k_first = malloc(sizeof(int) * (size_t)(m + 1));
    long *first_of_col = malloc(sizeof(long) * (size_t)(F * N));
    if (!nz || !md || !row || !col || !slot || !k_first || !first_of_col) {{
        free(nz); free(md); free(row); free(col); free(slot); free(k_first);
        free(first_of_col);
        return NULL;
    }}
    long k = 0, start = 0;
{rows_nz}
    qsort(nz, (size_t)k, 3 * sizeof(long), by_column);
    long nnz = 0;
    for (long e = 0; e < k; ++e) {{
        /* a repeated (row, column): the same slot (terms adds the entries there) */
        if (nnz && row[nnz - 1] == nz[3 * e] && col[nnz - 1] == nz[3 * e + 1]) continue;
        row[nnz] = (int)nz[3 * e]; col[nnz] = (int)nz[3 * e + 1];
        slot[nnz] = (int)nz[3 * e + 2]; ++nnz;
    }}
    for (long c = 0; c < F * N; ++c) first_of_col[c] = m;
    for (long e = 0; e < nnz; ++e)
        if (row[e] < first_of_col[col[e]]) first_of_col[col[e]] = row[e];
    for (long r = 0; r < m; ++r) k_first[r] = (int)r;
    for (long e = 0; e < nnz; ++e)
        if (first_of_col[col[e]] < k_first[row[e]]) k_first[row[e]] = (int)first_of_col[col[e]];
    free(nz); free(first_of_col);
    md->abi = CDYN_MODEL_ABI;
    md->n = (int)(F * N); md->m = (int)m; md->h = (int)m;
    md->np = (int)({n_scalar} + {n_indexed} * N); md->ninv = {ninv};
    md->mass = 0; md->nw = 0; md->nnz = (int)nnz;
    md->nz_row = row; md->nz_col = col; md->k_first = k_first;
    md->a_packed = 1; md->a_size = (int)(m * {per_row}); md->a_slot = slot;
    md->terms = cdyn_terms; md->constraints = cdyn_constraints;
    md->invariants = cdyn_invariants; md->energy_terms = cdyn_energy_terms;
    md->position_jac = cdyn_position_jac; md->velocity_jac = cdyn_velocity_jac;
    md->term_derivatives = NULL; md->acc_jac = NULL;
    md->acc_band1 = {acc_band1};
    return md;
}}"""
