"""darts.simulate: cloth simulated on the bundled body over the bundled clip, as arrays."""

import numpy as np
import pytest

import darts


@pytest.fixture(scope="module")
def skirt():
    return darts.simulate("skirt", frames=(1, 41), fps=24)


def test_simulate_returns_frames_of_the_garment(skirt):
    t = darts.Template.load("skirt")
    assert skirt.garments.shape == (8, len(t.V), 3)
    assert skirt.bodies.shape[0] == 8 and skirt.bodies.shape[2] == 3
    assert np.isfinite(skirt.garments).all()
    assert [f["frame"] for f in skirt.report["frames"]] == list(range(8))
    assert skirt.report["options"]["material"] == "cotton"


def test_simulated_cloth_stays_outside_the_body_and_moves_on_its_own(skirt):
    assert skirt.report["summary"]["max_depth_mm"] <= 1.0
    assert not skirt.report["summary"]["energy_rose"]
    skinned = darts.animate("skirt", frames=(1, 41))
    # The clip's own rate is 120 fps: at 24 fps frame k of the simulation is source frame 5 k.
    assert skinned.garments.shape[0] == 40
    apart = np.linalg.norm(skirt.garments[7] - skinned.garments[35], axis=1).max()
    assert apart > 0.05, f"the simulated skirt is within {apart} dm of the skinned one"


def test_the_same_call_gives_the_same_frames(skirt):
    again = darts.simulate("skirt", frames=(1, 41), fps=24)
    assert np.array_equal(again.garments, skirt.garments)


def test_bad_simulation_options_are_refused():
    with pytest.raises(ValueError, match="unknown material"):
        darts.simulate("skirt", frames=(1, 6), material="tweed")
    with pytest.raises(darts.SimError, match="substeps"):
        darts.simulate("skirt", frames=(1, 6), substeps=0)
