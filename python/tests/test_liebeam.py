"""Tests of the Python module: the physics seen through NumPy arrays (the
momentum map and kinetic energy rebuilt from the arrays, conservation, closed
forms of the static and modal problems), and the errors a user meets.

Run by ctest (python.bindings) with PYTHONPATH at the build tree's python/."""

import math
import os
import pathlib
import re

import numpy as np
import pytest

import liebeam


def flying(overrides=None):
    o = {"beam.elements": 16}
    o.update(overrides or {})
    return liebeam.load_config(liebeam.example("flying-beam"), overrides=o)


def spatial_momentum(r, R, mu):
    """J = Σ (R π + r × R p, R p): the momentum map from the arrays."""
    Rp = np.einsum("aij,aj->ai", R, mu[:, 3:])
    angular = np.einsum("aij,aj->ai", R, mu[:, :3]) + np.cross(r, Rp)
    return np.concatenate([angular.sum(axis=0), Rp.sum(axis=0)])


def test_quick_start_of_the_issue_works_as_written():
    cfg = liebeam.load_config(liebeam.example("flying-beam"), overrides={"beam.elements": 32})
    integ = liebeam.make_integrator(cfg)
    integ.step(1000)
    assert integ.positions().shape == (33, 3)
    assert integ.rotations().shape == (33, 3, 3)
    assert integ.momentum().shape == (6,)
    e = integ.energy()
    assert set(e) >= {"kinetic", "potential", "external_work", "total"}
    assert integ.steps == 1000 and integ.time == pytest.approx(1000 * cfg.dt, rel=1e-15)


@pytest.mark.parametrize("scheme", ["explicit", "implicit", "energy-momentum"])
def test_frames_are_rotations_and_the_momentum_map_is_conserved(scheme):
    integ = liebeam.make_integrator(flying({"integrator.scheme": scheme}))
    j0 = integ.momentum()
    integ.step(200)
    R = integ.rotations()
    assert np.abs(np.einsum("aki,akj->aij", R, R) - np.eye(3)).max() < 1e-13
    # Free flight: J is conserved to solver tolerance.
    assert np.abs(integ.momentum() - j0).max() < 1e-11 * np.abs(j0).max()


def test_arrays_rebuild_the_momentum_map_of_the_energy_momentum_scheme():
    """Its momenta are m𝕁ξ (those of the explicit and implicit schemes are
    their discrete Legendre transforms, which differ at O(Δt))."""
    integ = liebeam.make_integrator(flying({"integrator.scheme": "energy-momentum"}))
    integ.step(200)
    j = integ.momentum()
    rebuilt = spatial_momentum(integ.positions(), integ.rotations(), integ.momenta())
    assert np.abs(rebuilt - j).max() < 1e-12 * np.abs(j).max()


def test_energy_momentum_conserves_energy_and_kinetic_energy_is_half_xi_mu():
    integ = liebeam.make_integrator(flying({"integrator.scheme": "energy-momentum"}))
    e0 = integ.energy()["total"]
    integ.step(500)
    e = integ.energy()
    assert abs(e["total"] - e0) < 1e-11 * e0
    kinetic = 0.5 * np.einsum("ai,ai->", integ.twists(), integ.momenta())
    assert kinetic == pytest.approx(e["kinetic"], rel=1e-13)


def test_strains_and_stresses_give_the_stored_energy():
    # The energy–momentum scheme's potential is Φ of the poses' strains (the
    # explicit scheme's is its own staggered definition).
    cfg = liebeam.load_config(liebeam.example("cantilever"),
                              overrides={"integrator.scheme": "energy-momentum"})
    integ = liebeam.make_integrator(cfg)
    eta0 = integ.strains()
    assert eta0.shape == (10, 6)
    # Straight reference along E1: strain (0, 0, 0, 1, 0, 0) and λ = 0.
    assert np.abs(eta0 - np.array([0, 0, 0, 1, 0, 0])).max() < 1e-14
    assert np.abs(integ.stresses()).max() < 1e-9
    integ.step(2000)  # the ramped tip load has bent it
    # V = Σ_e ℓ_e ½ (η_e − η0_e)·λ_e, ℓ_e = L/N = 0.05 m.
    stored = 0.5 * 0.05 * np.einsum("ei,ei->", integ.strains() - eta0, integ.stresses())
    assert stored > 0
    assert stored == pytest.approx(integ.energy()["potential"], rel=1e-9)


def test_run_calls_the_observer_and_stops_at_the_duration():
    integ = liebeam.make_integrator(flying())
    times = []
    integ.run(0.1, observer=lambda i: times.append(i.time), every=10)
    n = round(0.1 / integ.dt)
    assert integ.steps == n
    assert len(times) == math.ceil(n / 10)
    assert times[-1] == pytest.approx(0.1, rel=1e-12)


def test_write_vtp_is_the_state(tmp_path):
    import xml.etree.ElementTree as ET
    integ = liebeam.make_integrator(flying())
    integ.step(30)
    path = tmp_path / "frame.vtp"
    integ.write_vtp(str(path))
    arrays = {d.get("Name"): np.array(d.text.split(), dtype=float).reshape(-1, int(d.get("NumberOfComponents", "1")))
              for d in ET.parse(path).getroot().iter("DataArray")}
    assert np.abs(arrays["points"] - integ.positions()).max() == 0
    assert np.abs(arrays["d1"] - integ.rotations()[:, :, 0]).max() == 0
    assert np.abs(arrays["stress"] - integ.stresses()).max() == 0
    assert float(arrays["TimeValue"][0, 0]) == integ.time
    with pytest.raises(ValueError, match="cannot write"):
        integ.write_vtp(str(tmp_path / "no-such-folder" / "frame.vtp"))


def test_set_nodes_gives_the_same_beam_as_its_config():
    cfg = liebeam.load_config(liebeam.example("cantilever"))
    a = liebeam.make_integrator(cfg)
    nodes = liebeam.load_config(liebeam.example("cantilever"))
    nodes.set_nodes(a.positions(), a.rotations())
    b = liebeam.make_integrator(nodes)
    a.step(300)
    b.step(300)
    assert np.abs(a.positions() - b.positions()).max() < 1e-12


def test_static_roll_up_closes_the_circle():
    s = liebeam.static(liebeam.load_config(liebeam.example("roll-up")))
    assert s["converged"] is True
    # M = 2πEI/L rolls the cantilever into a full circle: the tip is back at the root.
    assert np.linalg.norm(s["tip"]["position"]) < 1e-8
    assert len(s["nodes"]) == 11


def test_modes_of_the_steel_string_match_the_closed_forms():
    m = liebeam.modes(liebeam.load_config(liebeam.example("steel-string")), 6)
    f, cf = m["frequencies_hz"], m["closed_form_hz"]
    assert isinstance(f, np.ndarray) and f.shape == (6,)
    assert np.abs(f / cf - 1).max() < 1e-3
    assert f[0] == pytest.approx(f[1], rel=1e-12)  # the two transverse planes


def test_synth_returns_the_sound_and_synth_json():
    s = liebeam.synth(liebeam.load_config(liebeam.example("piano-c4"),
                                          overrides={"audio.duration": 0.05, "string.elements": 40}))
    x = s["channels_data"]
    assert x.shape == (s["channels"], s["samples"]) == (1, 2205)
    assert np.isfinite(x).all()
    assert s["peak"] == pytest.approx(np.abs(x).max(), rel=1e-12)


def test_a_struck_string_config_is_struck_by_its_hammer():
    cfg = liebeam.load_config(liebeam.example("piano-c4"), overrides={"audio.duration": 0.01})
    integ = liebeam.make_integrator(cfg)
    assert integ.scheme == "energy-momentum"
    assert integ.dt == pytest.approx(1 / 44100, rel=1e-15)
    integ.step(100)  # 2.3 ms: the hammer has hit (the string moved off its axis)
    assert np.abs(integ.positions()[:, 1:]).max() > 1e-5


@pytest.mark.parametrize("config", ["flying-beam", "piano-c4"])
def test_a_resumed_checkpoint_continues_bit_for_bit(config):
    """A new integrator of the same config, resumed from checkpoint(), takes
    the same steps to the last bit (the struck string: its hammer too)."""
    cfg = flying() if config == "flying-beam" else liebeam.load_config(
        liebeam.example("piano-c4"), overrides={"audio.duration": 0.01})
    first = liebeam.make_integrator(cfg)
    first.step(60)  # the hammer is on the string
    state = first.checkpoint()
    second = liebeam.make_integrator(cfg)
    second.resume(state)
    assert second.steps == first.steps
    first.step(80)
    second.step(80)
    assert np.array_equal(first.positions(), second.positions())
    assert np.array_equal(first.twists(), second.twists())
    assert first.energy() == second.energy()
    assert np.abs(first.positions() - liebeam.make_integrator(cfg).positions()).max() > 0
    with pytest.raises(ValueError, match="resume: checkpoint: truncated"):
        second.resume(state[: len(state) // 2])


def test_bad_input_raises_value_error_naming_the_key():
    with pytest.raises(ValueError, match=r"beam\.lenght.*did you mean 'beam\.length'"):
        flying({"beam.lenght": 3})
    with pytest.raises(ValueError, match=r"beam\.elements = -4"):
        flying({"beam.elements": -4})
    with pytest.raises(ValueError, match="unknown example"):
        liebeam.example("no-such-example")
    with pytest.raises(ValueError, match="cannot read"):
        liebeam.load_config("/nonexistent/config.toml")
    with pytest.raises(ValueError, match="positions must be"):
        flying().set_nodes(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="overrides"):
        flying({"beam.elements": object()})
    with pytest.raises(ValueError, match="nested deeper than 64 levels"):
        liebeam.load_config(".".join(["a"] * 100000) + " = 1")
    with pytest.raises(ValueError, match="16 MiB"):
        liebeam.load_config("/dev/zero")


def test_a_step_that_does_not_converge_raises_step_failure_and_keeps_the_state():
    integ = liebeam.make_integrator(flying({
        "integrator.scheme": "energy-momentum", "integrator.tolerance": 1e-16,
        "integrator.max_iterations": 1, "integrator.max_subdivisions": 0}))
    with pytest.raises(liebeam.StepFailure) as info:
        integ.step(5)
    e = info.value
    assert isinstance(e, RuntimeError)
    assert e.step == integ.steps  # the index of the step that failed (from 0)
    assert e.t == integ.time
    assert e.residual > 1e-16


def test_the_readme_python_example_runs():
    """The README's "From Python" block, as written (matplotlib off-screen)."""
    readme = pathlib.Path(os.environ.get("LIEBEAM_SOURCE_DIR", pathlib.Path(__file__).parents[2])) / "README.md"
    text = readme.read_text()
    section = text[text.index("## From Python"):]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    os.environ.setdefault("MPLBACKEND", "Agg")
    cwd = os.getcwd()
    try:
        os.chdir(pathlib.Path(os.environ.get("TMPDIR", "/tmp")))
        exec(compile(block, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
