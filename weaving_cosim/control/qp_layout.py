"""Index map of the tracking QP (``qp``): the decision vector z = [q_0 .. q_N (6 each), u~_0 .. u~_N (2 each),
(sigma_beta,k, sigma_r,k) k=1..N, sigma_HJI (max_humans x n_hji_steps)] and the row groups, in order, init,
dyn, ux, ubound, power, rate, env, slack, hji (see ``qp`` for what each holds).  The sparsity pattern is
fixed here, once per controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .settings import MPCSettings

NQ, NU = 6, 2
IUX, IUY, IR = 1, 2, 3


@dataclass(frozen=True)
class Layout:
    """Index map of the QP: variable offsets, row ranges and triplet slices of each block."""

    n_steps: int
    n_hji_rows: int
    n_var: int
    n_con: int
    var_q: int
    var_u: int
    var_env_slack: int
    var_hji_slack: int
    rows: dict
    """Row group name -> (start, stop)."""
    a_blocks: dict
    """Constraint block name -> slice into the A triplet list (construction order)."""
    p_blocks: dict
    """Cost block name -> slice into the P triplet list."""
    a_order: np.ndarray
    """Permutation: A triplet list -> CSC data order."""
    p_order: np.ndarray


def build_structure(s: MPCSettings, b_rear: float):
    """Triplets (row, col, initial value) of A and P and the ``Layout``; constant entries hold their values."""
    n = s.n_steps
    n_hji = s.max_humans * s.n_hji_steps
    var_q, var_u = 0, NQ * (n + 1)
    var_env = var_u + NU * (n + 1)
    var_hji = var_env + 2 * n
    n_var = var_hji + n_hji
    iq = lambda k, i: var_q + NQ * k + i  # noqa: E731
    iu = lambda k, c: var_u + NU * k + c  # noqa: E731
    rows_a, cols_a, vals_a, blocks, row_groups = [], [], [], {}, {}
    row = 0

    def block(name, entries, n_rows):
        nonlocal row
        start = len(vals_a)
        for r_off, col, val in entries:
            rows_a.append(row + r_off)
            cols_a.append(col)
            vals_a.append(val)
        blocks[name] = slice(start, len(vals_a))
        row_groups[name] = (row, row + n_rows)
        row += n_rows

    block("init", [(i, iq(0, i), 1.0) for i in range(NQ)], NQ)
    dyn = []
    for k in range(n):
        for i in range(NQ):
            r_off = NQ * k + i
            dyn += [(r_off, iq(k, j), 1.0) for j in range(NQ)]
            dyn += [(r_off, iq(k + 1, j), 1.0) for j in range(NQ)]
            dyn += [(r_off, iu(k, c), 1.0) for c in range(NU)]
            dyn += [(r_off, iu(k + 1, c), 1.0) for c in range(NU)]
    block("dyn", dyn, NQ * n)
    block("ux", [(k - 1, iq(k, IUX), 1.0) for k in range(1, n + 1)], n)
    block("ubound", [(NU * k + c, iu(k, c), 1.0) for k in range(n + 1) for c in range(NU)], NU * (n + 1))
    block("power", [e for k in range(n + 1) for e in ((k, iu(k, 1), 1.0), (k, iq(k, IUX), 1.0))], n + 1)
    block("rate", [e for k in range(1, n + 1) for e in ((k - 1, iu(k, 0), 1.0), (k - 1, iu(k - 1, 0), -1.0))], n)
    env = []
    for k in range(1, n + 1):
        r0, sb, sr = 4 * (k - 1), var_env + 2 * (k - 1), var_env + 2 * (k - 1) + 1
        env += [(r0, iq(k, IUY), 1.0), (r0, iq(k, IR), -b_rear), (r0, sb, -1.0)]
        env += [(r0 + 1, iq(k, IUY), -1.0), (r0 + 1, iq(k, IR), b_rear), (r0 + 1, sb, -1.0)]
        env += [(r0 + 2, iq(k, IR), 1.0), (r0 + 2, sr, -1.0)]
        env += [(r0 + 3, iq(k, IR), -1.0), (r0 + 3, sr, -1.0)]
    block("env", env, 4 * n)
    block("slack", [(i, var_env + i, 1.0) for i in range(2 * n + n_hji)], 2 * n + n_hji)
    hji = []
    for h in range(s.max_humans):
        for j in range(s.n_hji_steps):
            r_off = s.n_hji_steps * h + j
            hji += [(r_off, iu(j, 0), 1.0), (r_off, iu(j, 1), 1.0), (r_off, var_hji + r_off, 1.0)]
    block("hji", hji, n_hji)
    n_con = row

    # cost: diagonal error weights (ds, dpsi, e at nodes 1..N) and the input-difference tridiagonal
    rows_p, cols_p, p_blocks = [], [], {}
    start = 0
    for k in range(1, n + 1):
        for i in (0, 4, 5):
            rows_p.append(iq(k, i))
            cols_p.append(iq(k, i))
    p_blocks["err"] = slice(start, len(rows_p))
    start = len(rows_p)
    for k in range(n + 1):
        for c in range(NU):
            rows_p.append(iu(k, c))
            cols_p.append(iu(k, c))
    p_blocks["udiag"] = slice(start, len(rows_p))
    start = len(rows_p)
    for k in range(1, n + 1):
        for c in range(NU):
            rows_p.append(iu(k - 1, c))
            cols_p.append(iu(k, c))
    p_blocks["uoff"] = slice(start, len(rows_p))

    a_order = np.lexsort((np.asarray(rows_a), np.asarray(cols_a)))
    p_order = np.lexsort((np.asarray(rows_p), np.asarray(cols_p)))
    layout = Layout(n_steps=n, n_hji_rows=n_hji, n_var=n_var, n_con=n_con, var_q=var_q, var_u=var_u,
                    var_env_slack=var_env, var_hji_slack=var_hji, rows=row_groups, a_blocks=blocks,
                    p_blocks=p_blocks, a_order=a_order, p_order=p_order)
    return layout, (np.asarray(rows_a), np.asarray(cols_a), np.asarray(vals_a)), (np.asarray(rows_p),
                                                                                np.asarray(cols_p))
