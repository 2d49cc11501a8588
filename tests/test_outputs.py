"""Outputs that are off cost nothing: no per-step arrays unless the scene asks for them."""

import jax
import numpy as np

import rippljax as rj


def _per_step_leaves(scene, solver):
    layout = rj.layout_for(scene.length_over_sigma, solver)
    shapes = jax.eval_shape(lambda sc: rj.simulate(sc, solver, layout=layout), scene)
    return [leaf for leaf in jax.tree_util.tree_leaves(shapes) if leaf.shape == (layout.n_steps,)], layout


def test_no_trajectory_means_no_per_step_arrays():
    solver = rj.SmoothTracker()
    off, layout = _per_step_leaves(rj.figure_3("a"), solver)
    on, _ = _per_step_leaves(rj.figure_3("a", trajectory=True, lateral_force=True), solver)
    assert off == []
    assert len(on) == 4  # tip, support, time, lateral force


def test_compiled_memory_without_trajectory_has_no_per_step_buffers():
    solver = rj.SmoothTracker()
    sizes = {}
    for record in (False, True):
        scene = rj.figure_3("a", trajectory=record, lateral_force=record)
        layout = rj.layout_for(scene.length_over_sigma, solver)
        compiled = jax.jit(lambda sc: rj.simulate(sc, solver, layout=layout)).lower(scene).compile()
        sizes[record] = compiled.memory_analysis().output_size_in_bytes
    itemsize = np.dtype(jax.numpy.result_type(float)).itemsize
    assert sizes[True] - sizes[False] >= 4 * layout.n_steps * itemsize
    assert sizes[False] < 4 * layout.n_nodes * itemsize  # x and h, a few scalars


def test_trajectory_and_force_are_consistent():
    scene = rj.figure_3("a", trajectory=True, lateral_force=True)
    sim = rj.simulate(scene)
    force = 2.0 * 50.0 * (np.asarray(sim.support_nm) - np.asarray(sim.tip_nm)) / 50.0  # k σ (s - ξ), nN
    np.testing.assert_allclose(np.asarray(sim.lateral_force_nN), force, rtol=1e-4, atol=2e-2)  # float32 positions near 10 µm
    # stick-slip: the force rises during sticks and drops where the tip jumps forward
    drops = np.diff(np.asarray(sim.lateral_force_nN)) < -20.0
    jumps = np.diff(np.asarray(sim.tip_nm)) / 50.0
    np.testing.assert_array_equal(drops, jumps > 0.3)
    # a slip is a jump of more than 1σ from the fold (rippljax.solvers.slips.MIN_SLIP); the records hold the
    # tip at step ends, at most one ride (≤ 0.3σ) behind the fold: a jump of over 1.3σ between records is a
    # slip, one of under 1σ is not
    n = int(rj.observables(sim).n_slips)
    assert np.sum(jumps > 1.3) <= n <= np.sum(jumps > 1.0) and n >= 40
