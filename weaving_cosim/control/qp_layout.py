"""Index map of the tracking QP (``qp``): the decision vector z = [q_0 .. q_N (6 each), u~_0 .. u~_N (2 each),
(sigma_beta,k, sigma_r,k) k=1..N, sigma_HJI (max_humans x n_hji_steps)] and the row groups, in order, init,
dyn, ux, ubound, power, rate, env, slack, hji (see ``qp`` for what each holds).  The sparsity pattern is
fixed here, once per controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linearize import PATH_A_PATTERN, PATH_B_ROWS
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
    dyn_pos: np.ndarray
    """(N, 6, 16) index into the "dyn" block of each dynamics row's 16 entries (``qp.assemble_kernel``'s
    order), -1 where the entry is structurally zero (``linearize.PATH_A_PATTERN``, ``PATH_B_ROWS``)."""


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
    # dynamics row (k, i): entries 0-5 on q_k, 6-11 on q_{k+1}, 12-13 on u_k, 14-15 on u_{k+1} (``qp``), those
    # that the model can make nonzero only: I + h/2 A on the pattern of A plus its diagonal, B on its rows,
    # u_{k+1} on the long (FOH) steps
    on_q = PATH_A_PATTERN | np.eye(NQ, dtype=bool)
    dyn, dyn_pos = [], np.full((n, NQ, 2 * NQ + 2 * NU), -1, dtype=np.int64)
    for k in range(n):
        for i in range(NQ):
            r_off = NQ * k + i
            cand = [(j, iq(k, j)) for j in range(NQ) if on_q[i, j]]
            cand += [(NQ + j, iq(k + 1, j)) for j in range(NQ) if on_q[i, j]]
            if PATH_B_ROWS[i]:
                cand += [(2 * NQ + c, iu(k, c)) for c in range(NU)]
                if k >= s.n_short:
                    cand += [(2 * NQ + NU + c, iu(k + 1, c)) for c in range(NU)]
            for e, col in cand:
                dyn_pos[k, i, e] = len(dyn)
                dyn.append((r_off, col, 1.0))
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
                    p_blocks=p_blocks, a_order=a_order, p_order=p_order, dyn_pos=dyn_pos)
    return layout, (np.asarray(rows_a), np.asarray(cols_a), np.asarray(vals_a)), (np.asarray(rows_p),
                                                                                np.asarray(cols_p))
