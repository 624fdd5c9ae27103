"""The unrolled Tsit5 step against diffrax's own Tsit5: the same method, so the same solution.

Not bit for bit: the embedded error estimate is a difference of nearly equal terms, so a different
summation order changes it by ~1e-9 relative, which moves the step sizes slightly. Both are valid
Tsit5 solutions, so they must agree to within the solve's own tolerance (rtol 1e-7, atol 1e-10)
with the same step counts; a wrong coefficient would be off by orders of magnitude more.
"""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wobblejax as wj
from wobblejax._model import touchdown_state, vector_field
from wobblejax._solver import Tsit5


def solve(solver, shoe, v0, saveat, adjoint=None):
    return diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), solver, 0.0, 0.25, None, touchdown_state(v0),
        args=(wj.Body(), shoe, jnp.asarray(2.0)), saveat=saveat,
        stepsize_controller=diffrax.PIDController(rtol=1e-7, atol=1e-10), max_steps=4096,
        adjoint=adjoint or diffrax.RecursiveCheckpointAdjoint(),
    )  # fmt: skip


@pytest.mark.parametrize("shoe", [wj.Shoe.hard(), wj.Shoe.soft()], ids=["hard", "soft"])
def test_same_steps_and_solution_as_diffrax_tsit5(shoe):
    saveat = diffrax.SaveAt(t0=True, steps=True)
    ours, theirs = solve(Tsit5(), shoe, 0.8, saveat), solve(diffrax.Tsit5(), shoe, 0.8, saveat)
    assert int(ours.stats["num_accepted_steps"]) == int(theirs.stats["num_accepted_steps"])
    assert int(ours.stats["num_rejected_steps"]) == int(theirs.stats["num_rejected_steps"])
    used = np.isfinite(np.asarray(theirs.ts))
    np.testing.assert_allclose(ours.ts[used], theirs.ts[used], rtol=1e-7, atol=0)  # states: at common times below


@pytest.mark.parametrize("shoe", [wj.Shoe.hard(), wj.Shoe.soft()], ids=["hard", "soft"])
def test_dense_output_matches_diffrax_tsit5(shoe):
    saveat = diffrax.SaveAt(ts=jnp.linspace(0.0, 0.25, 251))
    ours, theirs = solve(Tsit5(), shoe, 0.6, saveat), solve(diffrax.Tsit5(), shoe, 0.6, saveat)
    np.testing.assert_allclose(ours.ys, theirs.ys, rtol=1e-7, atol=1e-10)


@pytest.mark.slow
def test_gradient_matches_diffrax_tsit5():
    def final_x1(v0, solver):
        return solve(solver, wj.Shoe.hard(), v0, diffrax.SaveAt(t1=True)).ys[-1, 0]

    ours = jax.grad(final_x1)(0.6, Tsit5())
    theirs = jax.grad(final_x1)(0.6, diffrax.Tsit5())
    np.testing.assert_allclose(ours, theirs, rtol=1e-6)
