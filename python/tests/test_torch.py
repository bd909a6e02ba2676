"""darts.torch.arap: an ARAP solve whose backward pass is the solve's adjoint, checked by
torch.autograd.gradcheck in double precision (hard handles, soft targets and weights, both
energies). Runs where PyTorch is installed; CI runs it in the PyTorch venv with
DARTS_REQUIRE_TORCH=1, so there it cannot be skipped."""

import os

import numpy as np
import pytest

if os.environ.get("DARTS_REQUIRE_TORCH") == "1":
    import torch
else:
    torch = pytest.importorskip("torch")

import darts  # noqa: E402
import darts.torch as dt  # noqa: E402


def bumpy_grid(n=4, seed=0):
    rng = np.random.default_rng(seed)
    xs = np.linspace(0.0, 1.0, n)
    V = np.array([[x, y, 0.15 * np.sin(3 * x) * np.cos(2 * y) + 0.02 * rng.uniform(-1, 1)] for y in xs for x in xs])
    F = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            F += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return V, np.array(F, dtype=np.int64)


def handles(V, n):
    b = np.array(list(range(n)) + list(range((n - 1) * n, n * n)), dtype=np.int64)
    bc = V[b].copy()
    bc[n:, 1] = 0.7
    bc[n:, 2] += 0.4
    return b, bc


@pytest.mark.parametrize("energy", [darts.ARAP_ENERGY_TYPE_SPOKES_AND_RIMS, darts.ARAP_ENERGY_TYPE_SPOKES])
def test_gradcheck_passes_for_the_handle_targets(energy):
    V, F = bumpy_grid()
    b, bc = handles(V, 4)
    solver = darts._darts.Arap(V, F, b, darts._energy_name(energy), None, None)
    bc_t = torch.tensor(bc, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(
        lambda t: dt.arap(V, F, b, t, energy=energy, solver=solver), (bc_t,), eps=1e-6, atol=1e-6, rtol=1e-5
    )


def test_gradcheck_passes_for_soft_targets_and_weights():
    n = 4
    V, F = bumpy_grid(n, 1)
    b = np.arange(n, dtype=np.int64)
    soft = np.arange((n - 1) * n, n * n, dtype=np.int64)
    st = V[soft].copy()
    st[:, 1] = 0.7
    st[:, 2] += 0.3
    solver = darts._darts.Arap(V, F, b, "spokes_and_rims", soft, None)
    bc_t = torch.tensor(V[b], dtype=torch.float64, requires_grad=True)
    st_t = torch.tensor(st, dtype=torch.float64, requires_grad=True)
    sw_t = torch.tensor([2.0, 3.0, 4.0, 5.0], dtype=torch.float64, requires_grad=True)
    f = lambda a, s, w: dt.arap(V, F, b, a, soft=soft, soft_targets=s, soft_weights=w, solver=solver)  # noqa: E731
    assert torch.autograd.gradcheck(f, (bc_t, st_t, sw_t), eps=1e-6, atol=1e-6, rtol=1e-5)


def test_the_forward_value_is_the_plain_solve():
    V, F = bumpy_grid()
    b, bc = handles(V, 4)
    U = dt.arap(V, F, b, torch.tensor(bc))
    U_np = darts.arap(V, F, b, bc, max_iter=1000, tol=0.0, acceleration=("lbfgs", 8))
    assert U.dtype == torch.float64 and U.shape == (V.shape[0], 3)
    assert np.abs(U.numpy() - U_np).max() < 1e-9


def test_a_loss_descends_through_the_solve():
    # Moving the handles along -grad lowers a loss on the deformed mesh: the gradient is usable.
    V, F = bumpy_grid()
    b, bc = handles(V, 4)
    goal = torch.tensor(V + np.array([0.0, 0.1, 0.2]))
    t = torch.tensor(bc, requires_grad=True)
    loss = ((dt.arap(V, F, b, t) - goal) ** 2).sum()
    loss.backward()
    with torch.no_grad():
        t2 = t - 0.05 * t.grad
    loss2 = ((dt.arap(V, F, b, t2) - goal) ** 2).sum()
    assert loss2.item() < loss.item()


def test_a_rest_mesh_that_requires_grad_is_refused():
    V, F = bumpy_grid()
    b, bc = handles(V, 4)
    with pytest.raises(ValueError, match="rest mesh"):
        dt.arap(torch.tensor(V, requires_grad=True), F, b, torch.tensor(bc))


def test_an_unconverged_forward_solve_is_warned_about_in_the_backward_pass():
    V, F = bumpy_grid()
    b, bc = handles(V, 4)
    t = torch.tensor(bc, requires_grad=True)
    U = dt.arap(V, F, b, t, max_iter=2)
    with pytest.warns(UserWarning, match="not converged"):
        U.sum().backward()
