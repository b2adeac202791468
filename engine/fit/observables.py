"""The model's values of the measured columns at the data times, and their derivatives
with respect to the free parameters, from a sensitivity run.

A coordinate x is q's column and d x/d theta its sensitivity; ``x_dot`` likewise; an
invariant or a definition I(t, q, q_dot, p) is evaluated and differentiated by the chain
rule, dI/d theta = I_q S_q + I_q_dot S_q_dot + I_theta, with I's gradients derived
symbolically.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from cdyn.engine.model.system import jacobian
from cdyn.engine.numeric.lambdified import compile_numpy


class Observables:
    """The columns of a fit as functions of a run (see the module).

    Parameters
    ----------
    spec : Spec
    parameter_names : tuple of str
        The model's parameter vector's names.
    columns : list of str
    free : list of str
        The fitted parameters (the run's sensitivities, in this order).
    """

    def __init__(self, spec, parameter_names, columns: list[str], free: list[str]):
        coords = list(spec.coordinates)
        self.n = len(coords)
        self.columns, self.free = list(columns), list(free)
        self._index = {}
        self._exprs = {}
        q, v = list(spec.q), list(spec.q_dot)
        p = [spec.parameters[k] for k in parameter_names]
        for name in columns:
            if name in coords:
                self._index[name] = coords.index(name)
            elif name.endswith("_dot") and name[:-4] in coords:
                self._index[name] = self.n + coords.index(name[:-4])
            else:
                e = spec.invariants.get(name, spec.definitions.get(name))
                E = sp.Matrix([e])
                self._exprs[name] = compile_numpy(
                    (spec.t, q, v, p),
                    [E, jacobian(E, tuple(q)), jacobian(E, tuple(v)), jacobian(E, tuple(p))])

    def evaluate(self, t: np.ndarray, q: np.ndarray, q_dot: np.ndarray, S: np.ndarray,
                 p: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (M, C), derivatives (M, C, k)) at the samples of a run.

        Parameters
        ----------
        t : ndarray (M,), q, q_dot : ndarray (M, n)
        S : ndarray (M, k, 2n)
            The run's sensitivities of the free parameters.
        p : ndarray
            The parameter vector the run used.
        P : ndarray (n_parameters, k)
            dp/d(free): how the parameter vector follows the free ones
            (:class:`~cdyn.engine.numeric.parameter_chain.ParameterChain`).
        """
        M, k = len(t), len(self.free)
        values = np.empty((M, len(self.columns)))
        D = np.empty((M, len(self.columns), k))
        y = np.hstack([q, q_dot])
        for c, name in enumerate(self.columns):
            if name in self._index:
                j = self._index[name]
                values[:, c] = y[:, j]
                D[:, c, :] = S[:, :, j]
                continue
            f = self._exprs[name]
            for i in range(M):
                e, e_q, e_v, e_p = f(t[i], q[i], q_dot[i], p)
                values[i, c] = float(np.asarray(e, dtype=float).ravel()[0])
                grad = np.hstack([np.asarray(e_q, dtype=float).reshape(-1),
                                  np.asarray(e_v, dtype=float).reshape(-1)])
                D[i, c, :] = S[i] @ grad + np.asarray(e_p, dtype=float).reshape(-1) @ P
        return values, D
