"""ARAP with gradients for PyTorch (optional: PyTorch is imported here only).

:func:`arap` solves an ARAP deformation in darts and returns a tensor whose backward pass is the
solve's exact adjoint (implicit differentiation of the converged local/global fixed point,
conjugate gradients preconditioned by the solve's own Cholesky factor): gradients reach the
handle targets ``bc`` and, when given, the soft targets and soft weights. The rest mesh ``V`` is
not differentiated (a ``V`` that requires grad is refused rather than given a silent zero).

Everything runs in double precision on the CPU; inputs on another device or dtype are copied,
and the result comes back on ``bc``'s device and dtype.

Examples
--------
>>> import torch, darts.torch
>>> bc = torch.tensor(targets, dtype=torch.float64, requires_grad=True)
>>> U = darts.torch.arap(V, F, b, bc)
>>> loss = ((U - goal) ** 2).sum()
>>> loss.backward()          # bc.grad is dL/d(bc)
"""

from __future__ import annotations

import warnings
from typing import Any, Optional, Tuple

import numpy as np
import torch

from . import ARAP_ENERGY_TYPE_DEFAULT, _darts, _energy_name, _solve_options

__all__ = ["arap"]

#: Above this relative stationarity of the forward solution, the backward pass warns.
STATIONARITY_WARNING = 1e-8


def _numpy(t: Any) -> np.ndarray:
    """A float64 C-contiguous copy of a tensor or array (an expanded gradient, of a sum say, has
    zero strides, and the native side takes rows)."""
    if isinstance(t, torch.Tensor):
        t = t.detach().to("cpu", torch.float64).numpy()
    return np.ascontiguousarray(t, dtype=np.float64)


def _indices(t: Any) -> np.ndarray:
    """Vertex or face indices of a tensor or array, as int64."""
    if isinstance(t, torch.Tensor):
        t = t.detach().cpu().numpy()
    return np.asarray(t, dtype=np.int64)


def _tensor(t: Any) -> torch.Tensor:
    """``t`` itself when a tensor (so gradients reach it), else a float64 tensor of it."""
    return t if isinstance(t, torch.Tensor) else torch.as_tensor(np.asarray(t, dtype=np.float64))


class _ArapFunction(torch.autograd.Function):
    """``(bc, soft_targets, soft_weights) -> U``, backward by :meth:`darts._darts.Arap.adjoint`."""

    @staticmethod
    def forward(  # type: ignore[override]
        ctx: Any,
        bc: torch.Tensor,
        soft_targets: torch.Tensor,
        soft_weights: torch.Tensor,
        solver: Any,
        start: np.ndarray,
        options: Tuple[Any, ...],
        adjoint: Tuple[float, int],
    ) -> torch.Tensor:
        bc_np = _numpy(bc)
        ctx.soft = None
        if soft_targets.numel() > 0:
            ctx.soft = (_numpy(soft_targets), _numpy(soft_weights))
            solver.set_soft_targets(ctx.soft[0])
            solver.set_soft_weights(ctx.soft[1])
        U, _ = solver.solve(bc_np, start, options)
        ctx.solver = solver
        ctx.U = U
        ctx.bc = bc_np
        ctx.adjoint = adjoint
        return torch.as_tensor(U, dtype=bc.dtype, device=bc.device)

    @staticmethod
    def backward(ctx: Any, grad_U: torch.Tensor) -> Tuple[Optional[torch.Tensor], ...]:  # type: ignore[override]
        solver = ctx.solver
        if ctx.soft is not None:
            # The solver is shared with later forward calls: put back this call's soft inputs.
            solver.set_soft_targets(ctx.soft[0])
            solver.set_soft_weights(ctx.soft[1])
        tolerance, max_iterations = ctx.adjoint
        g = solver.adjoint(ctx.U, ctx.bc, _numpy(grad_U), tolerance, max_iterations)
        if g["stationarity"] > STATIONARITY_WARNING:
            warnings.warn(
                f"darts.torch.arap: the forward solve is not converged (relative stationarity "
                f"{g['stationarity']:.1e}); its gradient is that of the converged solution. Raise "
                "max_iter or set tol = 0.",
                stacklevel=2,
            )
        as_t = lambda a: torch.as_tensor(a, dtype=grad_U.dtype, device=grad_U.device)  # noqa: E731
        d_soft_t = as_t(g["soft_targets"]) if ctx.soft is not None else None
        d_soft_w = as_t(g["soft_weights"]) if ctx.soft is not None else None
        return as_t(g["bc"]), d_soft_t, d_soft_w, None, None, None, None


def arap(
    V: Any,
    F: Any,
    b: Any,
    bc: torch.Tensor,
    energy: Any = ARAP_ENERGY_TYPE_DEFAULT,
    soft: Any = None,
    soft_targets: Optional[torch.Tensor] = None,
    soft_weights: Optional[torch.Tensor] = None,
    initial_guess: Any = None,
    max_iter: int = 1000,
    tol: float = 0.0,
    acceleration: Any = ("lbfgs", 8),
    adjoint_tol: float = 1e-12,
    adjoint_max_iter: int = 5000,
    solver: Any = None,
) -> torch.Tensor:
    """ARAP deformation of ``(V, F)`` with handles ``b`` at ``bc``, differentiable in ``bc``
    (and in ``soft_targets`` and ``soft_weights`` for the ``soft`` vertices).

    Parameters
    ----------
    V, F : rest positions (n, 3) and triangles (m, 3); not differentiated.
    b : (k,) handle vertices; ``bc`` : (k, 3) tensor of their targets.
    energy : as :class:`darts.ARAP` (spokes-and-rims by default).
    soft, soft_targets, soft_weights : optional soft-target vertices (s,), targets (s, 3) and
        weights (s,), each weight > 0.
    initial_guess : the solve's start (the rest positions by default).
    max_iter, tol, acceleration : the forward solve's options (as :meth:`darts.ARAP.solve`). The
        backward pass is the gradient of the converged solution, so the default runs all
        ``max_iter`` L-BFGS iterations (``tol = 0``); the backward pass warns when the solution it
        is given is not stationary to 1e-8 (relative), as after too few iterations.
    adjoint_tol, adjoint_max_iter : the adjoint's relative residual and iteration cap.
    solver : a ``darts._darts.Arap`` set up for the same ``V, F, b, soft`` to reuse (its
        factorization is kept across calls); built here when None.

    Returns
    -------
    U : (n, 3) tensor on ``bc``'s device and dtype.
    """
    if isinstance(V, torch.Tensor) and V.requires_grad:
        raise ValueError("V requires grad, but darts.torch.arap does not differentiate the rest mesh")
    bc = _tensor(bc)
    V_np = _numpy(V)
    has_soft = soft is not None and len(soft) > 0
    if has_soft and soft_targets is None:
        raise ValueError("soft vertices need soft_targets")
    if solver is None:
        soft_np = _indices(soft) if has_soft else None
        solver = _darts.Arap(V_np, _indices(F), _indices(b), _energy_name(energy), soft_np, None)
    if has_soft:
        st = _tensor(soft_targets)
        sw = st.new_ones((st.shape[0],)) if soft_weights is None else _tensor(soft_weights)
    else:
        st, sw = bc.new_zeros((0, 3)), bc.new_zeros((0,))
    start = V_np if initial_guess is None else _numpy(initial_guess)
    options = _solve_options(max_iter, tol, acceleration)
    return _ArapFunction.apply(bc, st, sw, solver, start, options, (float(adjoint_tol), int(adjoint_max_iter)))
