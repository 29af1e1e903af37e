import numpy as np
import pytest
import torch

from forecaster import available_forecasters, load_forecaster, register_forecaster
from forecaster.errors import CheckpointError, ConfigError, InputError
from forecaster.preprocess import normalise_depth, normalise_kinematics, unit_to_angle
from forecaster.registry import Forecaster, LastStride, NeuralForecaster, TerrainMean

RNG = np.random.default_rng(0)


def _inputs(t=117, hw=(60, 80)):
    k = RNG.normal(0, 1, (19, t))
    k[0] = np.linspace(-10, 30, t)  # thigh angle, deg
    return k, RNG.uniform(0.3, 6.0, hw), RNG.uniform(0.3, 6.0, hw)


def test_all_names_are_registered():
    names = set(available_forecasters())
    assert {"sftik", "vit-patchtst", "resnet-lstm", "mobilenet-mlp", "last-stride",
            "terrain-mean"} <= names  # fmt: skip


def test_last_stride_repeats_the_previous_thigh_angle():
    k, a, b = _inputs()
    out = load_forecaster("last-stride").predict(k, a, b)
    np.testing.assert_allclose(out, np.linspace(-10, 30, 100), atol=1e-12)  # resampled ramp


def test_terrain_mean_uses_the_label():
    f = TerrainMean.fit(np.stack([np.zeros(100), np.full(100, 2.0), np.full(100, 9.0)]),
                        np.array(["LW", "LW", "SA"]))  # fmt: skip
    k, a, b = _inputs()
    np.testing.assert_allclose(f.predict(k, a, b, terrain="LW"), 1.0)
    np.testing.assert_allclose(
        f.predict_batch([k, k], [a, a], [b, b], terrain=["SA", "LW"])[:, 0], [9, 1]
    )
    with pytest.raises(InputError, match="needs the ensuing stride's terrain"):
        f.predict(k, a, b)
    with pytest.raises(InputError, match="'RD' has no training mean"):
        f.predict(k, a, b, terrain="RD")


@pytest.mark.parametrize("name", ["sftik", "sftik:tiny", "resnet-lstm:tiny", "mobilenet-mlp:tiny",
                                  "vit-patchtst:tiny"])  # fmt: skip
def test_learned_models_answer_through_the_same_interface(name):
    f = load_forecaster(name, untrained=True)
    k, a, b = _inputs()
    one = f.predict(k, a, b)
    assert one.shape == (100,) and np.isfinite(one).all()
    k2, a2, b2 = _inputs(t=83, hw=(240, 320))  # other lengths and resolutions
    batch = f.predict_batch([k, k2], [a, a2], [b, b2])
    assert batch.shape == (2, 100)
    np.testing.assert_allclose(batch[0], one, atol=1e-4)


def test_predict_normalises_as_the_paper_does():
    f = load_forecaster("sftik:tiny", untrained=True)
    k, a, b = _inputs()
    kin = torch.from_numpy(normalise_kinematics(k))[None]
    ia = torch.from_numpy(normalise_depth(a, (224, 224)))[None, None]
    ib = torch.from_numpy(normalise_depth(b, (224, 224)))[None, None]
    with torch.no_grad():
        ref = unit_to_angle(f.model(kin, ia, ib).numpy()[0])
    np.testing.assert_allclose(f.predict(k, a, b), ref, atol=1e-5)


def test_bad_inputs_and_names_fail_clearly():
    f = load_forecaster("sftik:tiny", untrained=True)
    k, a, b = _inputs()
    with pytest.raises(InputError, match=r"\(19, T\)"):
        f.predict(k[:5], a, b)
    with pytest.raises(InputError, match="depth image must be"):
        f.predict(k, np.zeros((4, 4, 3)), b)
    with pytest.raises(ConfigError, match="unknown forecaster 'nope'"):
        load_forecaster("nope")
    with pytest.raises(CheckpointError, match="no checkpoint given"):
        load_forecaster("sftik:tiny")
    with pytest.raises(ConfigError, match="unknown config"):
        load_forecaster("sftik:huge", untrained=True)


def test_a_registered_factory_is_found_by_name():
    class Zero(Forecaster):
        name = "zero"

        def predict_batch(self, kinematics, image_prev, image_next, **_):
            return np.zeros((len(kinematics), 100))

    seen = {}

    def factory(checkpoint=None, **opts):
        seen.update(opts, checkpoint=checkpoint)
        return Zero()

    register_forecaster("zero-test", factory)
    k, a, b = _inputs()
    assert load_forecaster("zero-test", "ck.pt").predict(k, a, b).tolist() == [0.0] * 100
    assert seen["checkpoint"] == "ck.pt" and seen["device"] == "cpu"


def test_neural_and_reference_types():
    assert isinstance(load_forecaster("sftik:tiny", untrained=True), NeuralForecaster)
    assert isinstance(load_forecaster("last-stride"), LastStride)


@pytest.mark.slow
def test_compiled_forecaster_gives_the_eager_answer():
    """compile=True (torch.compile, frozen pre-packed weights) changes speed, not the forecast."""
    rng = np.random.default_rng(0)
    k = rng.normal(size=(19, 87))
    a, b = rng.uniform(0.3, 6, (120, 160)), rng.uniform(0.3, 6, (120, 160))
    eager = load_forecaster("sftik:tiny", untrained=True).predict(k, a, b)
    fast = load_forecaster("sftik:tiny", untrained=True, compile=True).predict(k, a, b)
    np.testing.assert_allclose(fast, eager, atol=1e-4)
