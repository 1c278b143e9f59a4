"""Derivation of the 2x1 block map from force balance (d = 2 and d = 3, every axis normal).

Two blocks carry uniform stresses ``s'`` and ``s''`` and constraint rows ``Q'`` and ``Q''``
(general symbols, Mandel coefficients).  They are joined across the plane with normal ``e_a``.
The derivation performed by :func:`derive_block_map` is, step by step, in sympy:

1. Write ``s' = s + D`` and ``s'' = s - D`` with ``s`` the average stress and ``D`` a general
   symmetric tensor (``d(d+1)/2`` unknowns).
2. Force balance across the plane, ``s' . n = s'' . n``, is solved for ``D``: it kills every
   component ``D_ia`` that carries the normal index, leaving exactly ``c`` tangential unknowns
   (the in-plane components, parametrised by their plain tensor entries ``D_ij``).
3. The constraints ``p'_ijkl s'_kl = 0`` and ``p''_ijkl s''_kl = 0`` are built from the full
   tensors ``p`` (reduced-row convention) and read off in reduced form.  They are linear in the
   tangential unknowns: ``Q' s + A' delta = 0`` and ``Q'' s - A'' delta = 0`` where ``A`` is the
   coefficient matrix extracted by sympy (``A = Q_tt S``, ``S = diag(1 or sqrt2)``, because
   ``delta`` holds plain tensor entries while ``Q_tt`` is the Mandel block).
4. The jump is eliminated with Cramer's rule on block 1, ``delta = -adj(A') Q' s / det(A')``,
   and substituted into block 2; clearing the denominator gives the ``c`` composite equations on
   the average stress, whose Mandel coefficient matrix is :attr:`BlockMap.derived`::

       R = det(A') Q'' + A'' adj(A') Q'   (= det S [det(Q'_tt) Q'' + Q''_tt adj(Q'_tt) Q']).

The published form ``B (Q'_tt^{-1} Q' + Q''_tt^{-1} Q'')`` is then *checked*, not assumed:
:func:`verify_identity` shows the exact polynomial identity ``adj(Q''_tt) R = det S * F`` with
the symmetric, division-free form (Mandel ``Q_tt``)::

    F = det(Q''_tt) adj(Q'_tt) Q' + det(Q'_tt) adj(Q''_tt) Q''
      = det(Q'_tt) det(Q''_tt) (Q'_tt^{-1} Q' + Q''_tt^{-1} Q'').

So ``R`` and ``F`` are the same constraint whenever ``det Q''_tt != 0`` (gauge ``adj(Q''_tt) /
det S``).  Using plain-tensor instead of Mandel coefficients for ``Q_tt`` multiplies ``Q_tt^{-1}``
on the left by ``S^{-1}``: a common gauge factor that changes nothing physical.  ``F`` is the
exposed :attr:`BlockMap.composite`.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import sympy as sp

from symbolic.conventions import (
    AXIS_NAMES,
    MANDEL_PAIRS,
    check_normal,
    component_names,
    mandel_index,
    mandel_weight,
    n_components,
    n_constraints,
    reduced_equations,
    rows_to_p,
    tangential_indices,
)


def block_symbols(dim: int, block: int) -> sp.Matrix:
    """Matrix of symbols for the Mandel rows of block 1 (``q'``) or block 2 (``q''``).

    Parameters
    ----------
    dim : int
        Spatial dimension.
    block : int
        1 or 2.

    Returns
    -------
    sympy.Matrix
        ``c x m``; entry ``[r, k]`` is the Mandel coefficient of row ``r`` on component ``k``
        (so an off-diagonal symbol equals ``sqrt 2`` times the tensor entry ``q_kl``).
    """
    if block not in (1, 2):
        raise ValueError(f"block must be 1 or 2, got {block!r}")
    prime = "'" * block
    names = component_names(dim)
    c = n_constraints(dim)
    if dim == 2:
        return sp.Matrix([[sp.Symbol(f"q{prime}_{{{n}}}", real=True) for n in names]])
    return sp.Matrix(
        [[sp.Symbol(f"q{prime}_{{{r},{n}}}", real=True) for n in names] for r in range(c)]
    )


def tangential_block(rows: sp.Matrix, dim: int, normal: int) -> sp.Matrix:
    """``Q_tt``: the ``c x c`` Mandel coefficients of ``rows`` on the tangential components."""
    return rows.extract(list(range(rows.rows)), list(tangential_indices(dim, normal)))


def division_free_form(rows1: sp.Matrix, rows2: sp.Matrix, dim: int, normal: int) -> sp.Matrix:
    """``det(Q''_tt) adj(Q'_tt) Q' + det(Q'_tt) adj(Q''_tt) Q''`` (Mandel ``Q_tt``).

    In d = 2 (``c = 1``) this is ``q''_tt q' + q'_tt q''``.
    """
    t1 = tangential_block(rows1, dim, normal)
    t2 = tangential_block(rows2, dim, normal)
    return (t2.det() * t1.adjugate() * rows1 + t1.det() * t2.adjugate() * rows2).expand()


def paper_form(rows1: sp.Matrix, rows2: sp.Matrix, dim: int, normal: int) -> sp.Matrix:
    """``Q'_tt^{-1} Q' + Q''_tt^{-1} Q''`` (the published form with ``B = 1``; has divisions)."""
    t1 = tangential_block(rows1, dim, normal)
    t2 = tangential_block(rows2, dim, normal)
    return t1.inv(method="ADJ") * rows1 + t2.inv(method="ADJ") * rows2


@dataclass(frozen=True)
class BlockMap:
    """The derived 2x1 block map for one dimension and one joining normal.

    Attributes
    ----------
    dim, normal : int
        Spatial dimension and axis index of the joining normal.
    rows1, rows2 : sympy.Matrix
        ``c x m`` symbols of the Mandel rows of block 1 (``q'``) and block 2 (``q''``).
    derived : sympy.Matrix
        Composite Mandel rows exactly as the elimination of the jump produced them.
    composite : sympy.Matrix
        The symmetric division-free form ``F`` (same constraint as ``derived``; see module doc).
    gauge : sympy.Matrix
        ``G`` with ``composite = G * derived`` identically (``adj(Q''_tt) / det S``).
    tangential : tuple of str
        Names of the tangential components (the columns of ``Q_tt``).
    force_balance : dict
        Solution of ``s' . n = s'' . n`` for the jump ``D`` (which components vanish).
    jump_unknowns : tuple of sympy.Symbol
        The tangential jump components that remain free after force balance.
    """

    dim: int
    normal: int
    rows1: sp.Matrix
    rows2: sp.Matrix
    derived: sp.Matrix
    composite: sp.Matrix
    gauge: sp.Matrix
    tangential: tuple[str, ...]
    force_balance: dict = field(repr=False)
    jump_unknowns: tuple[sp.Symbol, ...] = field(repr=False)

    @property
    def symbols1(self) -> tuple[sp.Symbol, ...]:
        """Symbols of block 1 in row-major order."""
        return tuple(self.rows1)

    @property
    def symbols2(self) -> tuple[sp.Symbol, ...]:
        """Symbols of block 2 in row-major order."""
        return tuple(self.rows2)

    def substitution(self, rows1: Any, rows2: Any) -> dict[sp.Symbol, sp.Expr]:
        """Mapping from the block symbols to the given values (``c x m`` array-likes)."""
        v1 = sp.Matrix(rows1).reshape(self.rows1.rows, self.rows1.cols)
        v2 = sp.Matrix(rows2).reshape(self.rows2.rows, self.rows2.cols)
        mapping = dict(zip(self.symbols1, v1, strict=True))
        mapping.update(zip(self.symbols2, v2, strict=True))
        return mapping

    def subs(self, *args: Any, **kwargs: Any) -> sp.Matrix:
        """``composite.subs(...)`` (same signature as :meth:`sympy.Matrix.subs`)."""
        return self.composite.subs(*args, **kwargs)

    def evaluate(self, rows1: Any, rows2: Any) -> sp.Matrix:
        """Composite Mandel rows for the given block rows (exact if the inputs are exact)."""
        return self.composite.xreplace(self.substitution(rows1, rows2)).applyfunc(sp.expand)

    def latex(self, which: str = "composite") -> str:
        """LaTeX of ``q = composite`` (or of ``derived`` / ``gauge`` with ``which``)."""
        matrix = {"composite": self.composite, "derived": self.derived, "gauge": self.gauge}[
            which]
        label = {"composite": "q", "derived": "R", "gauge": "G"}[which]
        return f"{label}^{{({AXIS_NAMES[self.normal]})}} = {sp.latex(matrix)}"

    def __str__(self) -> str:
        return (
            f"BlockMap(dim={self.dim}, normal={AXIS_NAMES[self.normal]}, tangential="
            f"{self.tangential}, composite={self.composite.tolist()})"
        )


def _stress_symbols(name: str, dim: int) -> tuple[sp.Matrix, dict[tuple[int, int], sp.Symbol]]:
    entries = {
        (i, j): sp.Symbol(f"{name}_{{{AXIS_NAMES[i]}{AXIS_NAMES[j]}}}", real=True)
        for i, j in MANDEL_PAIRS[dim]
    }
    tensor = sp.Matrix(dim, dim, lambda i, j: entries[(min(i, j), max(i, j))])
    return tensor, entries


def derive_block_map(dim: int, normal: int) -> BlockMap:
    """Derive the composite constraint from force balance (uncached; see :func:`block_map`).

    Parameters
    ----------
    dim : int
        Spatial dimension, 2 or 3.
    normal : int
        Axis index of the joining normal.

    Returns
    -------
    BlockMap
        The derived map; see the module docstring for the steps.
    """
    check_normal(dim, normal)
    c = n_constraints(dim)
    rows1 = block_symbols(dim, 1)
    rows2 = block_symbols(dim, 2)
    s, s_entries = _stress_symbols("s", dim)
    jump, jump_entries = _stress_symbols("D", dim)
    s1 = s + jump
    s2 = s - jump

    # Step 2: force balance across the plane with unit normal e_normal.
    n = sp.Matrix([1 if k == normal else 0 for k in range(dim)])
    balance = list(s1 * n - s2 * n)
    normal_jumps = [jump_entries[k] for k in jump_entries if normal in k]
    force_balance = sp.solve(balance, normal_jumps, dict=True)
    if len(force_balance) != 1:
        raise RuntimeError("force balance did not have a unique solution for the normal jump")
    force_balance = force_balance[0]
    free_jump = tuple(v for k, v in jump_entries.items() if normal not in k)
    if len(free_jump) != c:
        raise RuntimeError("number of tangential jump unknowns differs from c")

    # Step 3: the two blocks' constraints, from the full tensors p.
    eqs1 = [e.subs(force_balance) for e in reduced_equations(rows_to_p(rows1, dim), s1, dim)]
    eqs2 = [e.subs(force_balance) for e in reduced_equations(rows_to_p(rows2, dim), s2, dim)]
    a1, rhs1 = sp.linear_eq_to_matrix(eqs1, list(free_jump))  # a1 delta = rhs1 = -Q' s
    a2, rhs2 = sp.linear_eq_to_matrix(eqs2, list(free_jump))  # a2 delta = rhs2 = -Q'' s
    # Step 4: eliminate the jump with block 1 (Cramer) and clear the denominator det(a1).
    det1 = a1.det()
    delta_times_det = a1.adjugate() * rhs1
    composite_eqs = [
        sp.expand(a2[r, :].dot(delta_times_det) - det1 * rhs2[r]) for r in range(c)
    ]
    s_list = [s_entries[k] for k in MANDEL_PAIRS[dim]]
    coeffs, remainder = sp.linear_eq_to_matrix(composite_eqs, s_list)
    if any(sp.expand(x) != 0 for x in remainder):
        raise RuntimeError("composite equations are not homogeneous in the average stress")
    # Coefficients on plain tensor entries s_kl -> Mandel coefficients (divide by sqrt 2).
    derived = sp.Matrix(
        c, n_components(dim),
        lambda r, k: sp.expand(coeffs[r, k] / mandel_weight(dim, k)),
    )
    composite = division_free_form(rows1, rows2, dim, normal)
    det_s = sp.Mul(*[mandel_weight(dim, k) for k in tangential_indices(dim, normal)])
    gauge = (tangential_block(rows2, dim, normal).adjugate() / det_s).applyfunc(sp.expand)
    names = component_names(dim)
    return BlockMap(
        dim=dim,
        normal=normal,
        rows1=rows1,
        rows2=rows2,
        derived=derived,
        composite=composite,
        gauge=gauge,
        tangential=tuple(names[k] for k in tangential_indices(dim, normal)),
        force_balance=force_balance,
        jump_unknowns=free_jump,
    )


@cache
def block_map(dim: int, normal: int) -> BlockMap:
    """The derived 2x1 block map (cached).

    Parameters
    ----------
    dim : int
        Spatial dimension, 2 or 3.
    normal : int
        Axis index of the joining normal (0 = x, 1 = y, 2 = z).

    Returns
    -------
    BlockMap
        Inspectable result: ``.rows1``/``.rows2`` (symbols), ``.composite`` (Mandel rows of the
        composite in the symmetric division-free gauge), ``.derived`` (raw elimination result),
        ``.subs``, ``.evaluate``, ``.latex()``.

    Examples
    --------
    >>> bm = block_map(2, 0)
    >>> bm.composite  # doctest: +SKIP
    Matrix([[q'_{xx}*q''_{yy} + q''_{xx}*q'_{yy}, 2*q'_{yy}*q''_{yy}, ...]])
    """
    return derive_block_map(dim, normal)


# ----------------------------------------------------------------------------------- checks
def identity_residual(dim: int, normal: int) -> sp.Matrix:
    """``adj(Q''_tt) R - det S * F``, expanded: the zero matrix iff the identity holds.

    ``R`` is the derived composite, ``F`` the division-free form of the published formula.
    """
    bm = block_map(dim, normal)
    det_s = sp.Mul(*[mandel_weight(dim, k) for k in tangential_indices(dim, normal)])
    t2 = tangential_block(bm.rows2, dim, normal)
    return (t2.adjugate() * bm.derived - det_s * bm.composite).applyfunc(sp.expand)


def paper_form_residual(dim: int, normal: int) -> sp.Matrix:
    """``F - det(Q'_tt) det(Q''_tt) (Q'_tt^{-1} Q' + Q''_tt^{-1} Q'')``, cancelled (zero)."""
    bm = block_map(dim, normal)
    t1 = tangential_block(bm.rows1, dim, normal)
    t2 = tangential_block(bm.rows2, dim, normal)
    scaled = t1.det() * t2.det() * paper_form(bm.rows1, bm.rows2, dim, normal)
    return (bm.composite - scaled).applyfunc(sp.cancel)


def alternative_form_residual(dim: int, normal: int) -> sp.Matrix:
    """``adj(Q'_tt) [det(Q''_tt) Q' + Q'_tt adj(Q''_tt) Q''] - F`` (the primer's second form)."""
    bm = block_map(dim, normal)
    t1 = tangential_block(bm.rows1, dim, normal)
    t2 = tangential_block(bm.rows2, dim, normal)
    alt = t2.det() * bm.rows1 + t1 * t2.adjugate() * bm.rows2
    return (t1.adjugate() * alt - bm.composite).applyfunc(sp.expand)


def verify_identity(dim: int, normal: int) -> bool:
    """True iff the derived composite equals the published formula up to the stated gauge."""
    return identity_residual(dim, normal).is_zero_matrix and alternative_form_residual(
        dim, normal).is_zero_matrix


def random_rational_rows(dim: int, rng: random.Random, size: int = 9) -> sp.Matrix:
    """Random ``c x m`` rational Mandel rows (numerators in ``[-size, size]``, denominators 1-4)."""
    c, m = n_constraints(dim), n_components(dim)
    return sp.Matrix(
        c, m, lambda r, k: sp.Rational(rng.randint(-size, size), rng.randint(1, 4))
    )


def generic_pair(dim: int, normal: int, rng: random.Random) -> tuple[sp.Matrix, sp.Matrix]:
    """Two random rational blocks whose ``Q_tt`` are both invertible (the generic case)."""
    while True:
        r1 = random_rational_rows(dim, rng)
        r2 = random_rational_rows(dim, rng)
        if (tangential_block(r1, dim, normal).det() != 0
                and tangential_block(r2, dim, normal).det() != 0):
            return r1, r2


def first_principles_rows(rows1: sp.Matrix, rows2: sp.Matrix, dim: int, normal: int) -> sp.Matrix:
    """Composite Mandel rows from the full linear system, by exact null spaces (no formula).

    Unknowns: the Mandel vectors of ``s`` and ``D``.  Equations: ``D . n = 0`` (force balance),
    ``Q'(s + D) = 0``, ``Q''(s - D) = 0``.  The composite row space is the orthogonal
    complement of the projection of the solution space onto ``s``.  Handles degenerate blocks
    (the number of returned rows can then exceed ``c``).
    """
    m = n_components(dim)
    normal_rows = []
    for i in range(dim):
        k = mandel_index(dim, i, normal)
        row = [0] * (2 * m)
        row[m + k] = 1
        normal_rows.append(row)
    system = sp.Matrix(normal_rows)
    system = system.col_join(rows1.row_join(rows1)).col_join(rows2.row_join(-rows2))
    solutions = system.nullspace()
    if not solutions:
        return sp.eye(m)
    s_part = sp.Matrix.hstack(*[v[:m, 0] for v in solutions])
    complement = s_part.T.nullspace()
    return sp.Matrix.vstack(*[v.T for v in complement]) if complement else sp.zeros(0, m)


def same_row_space(a: sp.Matrix, b: sp.Matrix) -> bool:
    """Exact test that two sets of rows span the same space (rank statement)."""
    ra, rb = a.rank(), b.rank()
    return ra == rb == a.col_join(b).rank()


def rank_check(dim: int, normal: int, n_points: int = 5, seed: int = 0) -> bool:
    """Exact rank check at random rational points: composite == first-principles row space."""
    rng = random.Random(seed)
    bm = block_map(dim, normal)
    for _ in range(n_points):
        r1, r2 = generic_pair(dim, normal, rng)
        if not same_row_space(bm.evaluate(r1, r2), first_principles_rows(r1, r2, dim, normal)):
            return False
    return True


__all__ = [
    "BlockMap",
    "alternative_form_residual",
    "block_map",
    "block_symbols",
    "derive_block_map",
    "division_free_form",
    "first_principles_rows",
    "generic_pair",
    "identity_residual",
    "paper_form",
    "paper_form_residual",
    "random_rational_rows",
    "rank_check",
    "same_row_space",
    "tangential_block",
    "verify_identity",
]
