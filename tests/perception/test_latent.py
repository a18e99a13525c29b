"""The latent perceivers on recordings built by hand (any source, not only the kitchen):
shapes, batch-equals-stacked, seeded determinism, checkpoints, errors, accumulation."""

import pickle

import numpy as np
import pytest
import torch

from beliefplan.errors import (
    CheckpointError,
    InvalidInputError,
    NotFittedError,
    ParameterRangeError,
    RecordingError,
    UnknownNameError,
)
from beliefplan.perception import (
    GroupVAEPerceiver,
    LatentFilterPerceiver,
    latent_filter,
    load_perceiver,
)
from beliefplan.perception.base import Observation
from beliefplan.perception.group_vae import SequentialGroupVAE
from beliefplan.perception.kalman import accumulate, kalman_update
from beliefplan.perception.latent import MIN_LENGTH
from beliefplan.perception.latent_filter import LatentFilter
from beliefplan.perception.nets import (
    ConvDecoder,
    ConvEncoder,
    kl_normal,
    product_of_gaussians,
    seeded,
)
from beliefplan.perception.sequences import evaluation_sequences, training_sequences
from beliefplan.perception.signals import SignalShaper, resample
from beliefplan.recording import HapticRecording

CHANNELS = ("right.D1.fx", "right.D1.fy", "right.D1.fz", "right.C1.z")
TINY = dict(length=MIN_LENGTH, epochs=2, batch_size=16, n_samples=16, cv=3)


def _recording(rng, props, action, n=None):
    """A press (action 'press') or a slide ('slide'): force rises with the hardness, rings
    at a frequency set by the elasticity; the slide adds friction from the adhesiveness."""
    n = n or int(rng.integers(200, 320))
    t = np.linspace(0.0, 1.0, n)
    hard, elast, adh = props[0], props[2], props[5]
    fz = hard * t + 0.05 * np.sin(2 * np.pi * (3 + 10 * elast) * t)
    fx = (adh * t if action == "slide" else 0.01 * t) + 0.0 * t
    data = np.stack([fx, 0.02 * np.sin(5 * t), fz, -0.02 * t], axis=1)
    data = data + 0.01 * rng.standard_normal(data.shape)
    speed = 0.02 * (1 + 0.05 * rng.uniform(-1, 1))
    return HapticRecording(data, CHANNELS, 100.0, action, {"speed": speed})


@pytest.fixture(scope="module")
def synthetic():
    """30 objects of 3 classes, each probed by both actions, as a user's own data."""
    rng = np.random.default_rng(7)
    protos = np.array([[0.2, 0.5, 0.8, 0.4, 0.3, 0.1], [0.8, 0.2, 0.3, 0.6, 0.7, 0.2],
                       [0.5, 0.7, 0.5, 0.2, 0.1, 0.9]])
    recs, y, groups = [], [], []
    for obj in range(30):
        p = protos[obj % 3]
        for action in ("press", "slide"):
            recs.append(_recording(rng, np.clip(p + 0.03 * rng.standard_normal(6), 0, 1),
                                   action))
            y.append(p)
            groups.append(obj)
    return recs, np.array(y), np.array(groups)


@pytest.fixture(scope="module")
def fitted(synthetic):
    recs, y, groups = synthetic
    return {
        "group-vae": GroupVAEPerceiver(**TINY).fit(recs, y, groups),
        "kalman": GroupVAEPerceiver(accumulate="kalman", **TINY).fit(recs, y, groups),
        "latent-filter": LatentFilterPerceiver(**TINY).fit(recs, y, groups),
    }


# ---------------------------------------------------------------------- signals, sequences
def test_resample_keeps_the_ends_and_the_shape():
    data = np.arange(10.0)[:, None] * np.array([1.0, -2.0])
    out = resample(data, 37)
    assert out.shape == (37, 2)
    np.testing.assert_allclose(out[[0, -1]], data[[0, -1]])
    np.testing.assert_allclose(np.diff(out[:, 0]), 9 / 36)


def test_shaper_standardizes_and_zero_fills_missing_channels(synthetic):
    recs = synthetic[0]
    sh = SignalShaper(64).fit(recs)
    x = sh.signals(recs)
    assert x.shape == (len(recs), 64, len(CHANNELS)) and x.dtype == np.float32
    np.testing.assert_allclose(x.reshape(-1, 4).mean(0), 0.0, atol=1e-5)
    # a recording with only two of the channels reads zero (the mean) on the other two
    part = HapticRecording(recs[0].data[:, :2], CHANNELS[:2], 100.0, "press", {})
    z = sh.signals([part])[0]
    assert np.all(z[:, 2:] == 0.0) and np.allclose(z[:, :2], x[0, :, :2], atol=1e-5)
    codes = sh.action_codes(recs[:2])
    assert codes.shape == (2, 3)  # press, slide one-hot + speed
    np.testing.assert_array_equal(codes[:, :2], [[1, 0], [0, 1]])


def test_shaper_errors_name_the_problem(synthetic):
    sh = SignalShaper(64).fit(synthetic[0])
    other = HapticRecording(np.zeros((20, 1)), ("left.D1.fx",), 100.0, "press", {})
    with pytest.raises(RecordingError, match="none of the 4 channels"):
        sh.signals([other])
    unknown = HapticRecording(np.zeros((20, 4)), CHANNELS, 100.0, "shake", {})
    with pytest.raises(UnknownNameError, match="shake"):
        sh.action_codes([unknown])


def test_training_sequences_follow_algorithm_1():
    groups = np.repeat(np.arange(5), 4)
    actions = np.tile(np.array(["a", "b", "c", "d"]), 5)
    idx, mask = training_sequences(groups, actions, np.random.default_rng(0))
    assert idx.shape == (20, 4) and mask.all()
    assert sorted(idx[:, 0].tolist()) == list(range(20))  # every probe starts one sequence
    for row in idx:
        assert len(set(groups[row])) == 1  # one object
        assert len(set(actions[row])) == 4  # one probe per action
    # an object with two actions gives a masked row of two
    idx, mask = training_sequences(np.array([0, 0, 1]), np.array(["a", "b", "a"]),
                                   np.random.default_rng(0))
    assert mask.sum(1).tolist() in ([2, 2, 1], [2, 1, 2], [1, 2, 2])


def test_evaluation_sequences_shapes():
    groups = np.repeat(np.arange(3), 2)
    actions = np.tile(np.array(["a", "b"]), 3)
    idx, mask = evaluation_sequences(groups, actions, np.random.default_rng(1), per_object=4,
                                     length=4)
    assert idx.shape == (12, 4) and mask.sum(1).tolist() == [2] * 12


# ---------------------------------------------------------------------- torch modules
def test_conv_encoder_decoder_batch_shapes():
    with seeded(0):
        enc = ConvEncoder(3, 256).eval()
        dec = ConvDecoder(5, 3, 256).eval()
    x = torch.randn(2, 4, 256, 3, generator=torch.Generator().manual_seed(0))
    assert enc(x).shape == (2, 4, enc.out_dim)
    mean, logvar = dec(torch.randn(2, 4, 5))
    assert mean.shape == logvar.shape == (2, 4, 256, 3)


@pytest.mark.parametrize("kind", ["group-vae", "latent-filter"])
def test_a_batch_equals_the_stacked_single_items(kind):
    gen = torch.Generator().manual_seed(3)
    x = torch.randn(5, 3, MIN_LENGTH, 4, generator=gen)
    a = torch.randn(5, 3, 2, generator=gen)
    with seeded(1):
        model = (SequentialGroupVAE(4, MIN_LENGTH, 2) if kind == "group-vae"
                 else LatentFilter(4, MIN_LENGTH, 2)).eval()
    with torch.no_grad():
        args = (x, None) if kind == "group-vae" else (x, a)
        batch = model.infer(*args)
        for i in range(5):
            one = model.infer(x[i:i + 1], None) if kind == "group-vae" else \
                model.infer(x[i:i + 1], a[i:i + 1])
            for b, o in zip(batch, one, strict=True):
                torch.testing.assert_close(b[i:i + 1], o, rtol=1e-5, atol=1e-5)


def test_losses_are_finite_and_differentiable():
    gen = torch.Generator().manual_seed(4)
    x = torch.randn(3, 2, MIN_LENGTH, 4, generator=gen)
    a = torch.randn(3, 2, 2, generator=gen)
    mask = torch.tensor([[True, True], [True, False], [True, True]])
    for model in (SequentialGroupVAE(4, MIN_LENGTH, 2), SequentialGroupVAE(4, MIN_LENGTH, 2,
                  style_dim=0), LatentFilter(4, MIN_LENGTH, 2, n_labels=2),
                  LatentFilter(4, MIN_LENGTH, 2, transition_z=False),
                  LatentFilter(4, MIN_LENGTH, 2, n_labels=2, y_evidence="prefix")):
        loss = model.sequence_loss(x, a, mask, gen, labels=torch.tensor([0, 1, 0]))
        assert torch.isfinite(loss)
        loss.backward()
        assert all(p.grad is not None for p in model.decoder.parameters())


def test_prefix_evidence_is_the_earlier_probes_and_the_final_content(monkeypatch):
    # with the means for draws, "prefix" adds to "current", per sequence, the KL of every
    # earlier probe's filtered z under each later y, and the content after the last probe's
    monkeypatch.setattr(latent_filter, "sample", lambda mu, logvar, generator=None: mu)
    gen = torch.Generator().manual_seed(6)
    x = torch.randn(3, 3, MIN_LENGTH, 4, generator=gen)
    a = torch.randn(3, 3, 2, generator=gen)
    mask = torch.tensor([[True, True, True], [True, False, False], [True, True, False]])
    with seeded(2):
        model = LatentFilter(4, MIN_LENGTH, 2).eval()  # rows independent of each other
    with torch.no_grad():
        loss = {}
        for kind in ("current", "prefix"):
            model.y_evidence = kind
            loss[kind] = model.sequence_loss(x, a, mask) * len(x)
        expected = 0.0
        for i, n in enumerate(mask.sum(1).tolist()):  # each sequence without its padding
            ai = a[i:i + 1, :n]
            y_mu, y_lv, f_mu, f_lv = model.infer(x[i:i + 1, :n], ai)
            z_prev = torch.cat([torch.zeros(1, 1, model.z_dim), f_mu[:, :-1]], dim=1)
            for t in range(1, n + 1):  # y after t probes: before probe t + 1, or the last
                y = y_mu[:, t - 1, None].expand(-1, t, -1)
                p_mu, p_lv = model.z_prior(z_prev[:, :t], y, ai[:, :t])
                expected += kl_normal(f_mu[:, :t], f_lv[:, :t], p_mu, p_lv).sum()
            expected += kl_normal(y_mu[:, -1], y_lv[:, -1]).sum()
    torch.testing.assert_close(loss["prefix"] - loss["current"], model.beta(1.0) * expected,
                               rtol=1e-4, atol=1e-3)
    assert expected > 0
    with pytest.raises(ValueError, match="y_evidence"):
        LatentFilter(4, MIN_LENGTH, 2, y_evidence="all")


def test_kalman_accumulation_is_the_product_of_gaussians():
    rng = np.random.default_rng(5)
    means, var = rng.normal(size=(2, 3, 4)), rng.uniform(0.1, 2.0, size=(2, 3, 4))
    m, v = accumulate(means, var)
    # filterpy, one measurement at a time, gives the same posterior
    for i in range(2):
        mean, cov = np.zeros(4), np.eye(4)
        for t in range(3):
            mean, cov = kalman_update(mean, cov, means[i, t], var[i, t])
            np.testing.assert_allclose(m[i, t], mean, rtol=1e-10)
            np.testing.assert_allclose(v[i, t], np.diag(cov), rtol=1e-10)
    assert np.all(np.diff(v, axis=1) < 0)  # every probe shrinks the variance
    pm, plv = product_of_gaussians(*(torch.as_tensor(z) for z in (
        np.zeros(4), np.zeros(4), means[0, 0], np.log(var[0, 0]))))
    np.testing.assert_allclose(pm.numpy(), m[0, 0], rtol=1e-6)
    np.testing.assert_allclose(np.exp(plv.numpy()), v[0, 0], rtol=1e-6)
    # a masked step keeps the state
    m2, _ = accumulate(means, var, np.array([[True, False, True], [True, True, True]]))
    np.testing.assert_array_equal(m2[0, 1], m2[0, 0])


# ---------------------------------------------------------------------- perceivers
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["group-vae", "kalman", "latent-filter"])
def test_observe_accumulates_and_matches_sequence_encoding(fitted, synthetic, kind):
    model = fitted[kind]
    recs = synthetic[0][:2]  # one object's press and slide
    first = model.observe(recs[0])
    second = model.observe(recs[1], context=first)
    assert isinstance(second, Observation) and second.state.steps == 2
    assert first.mean.shape == (6,) and np.all((first.mean >= 0) & (first.mean <= 1))
    np.linalg.cholesky(second.cov)
    # one probe at a time equals the batched sequence encoding
    x = model.shaper_.signals(recs)[None]
    a = model.shaper_.action_codes(recs)[None]
    c_mu, c_var, _, _ = model.encode(x, a, np.ones((1, 2), dtype=bool))
    np.testing.assert_allclose(second.latent[0], c_mu[0, 1], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(second.latent[1], c_var[0, 1], rtol=1e-5, atol=1e-6)
    assert set(model.cov_) == set(model.oof_) == {"press", "slide"}
    assert model.oof_["press"].shape == (30, 6)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["group-vae", "latent-filter"])
def test_covariance_is_the_residual_widened_by_excess_latent_spread(fitted, synthetic, kind):
    import copy

    model = copy.copy(fitted[kind])
    model.uncertainty = "residual"
    r, mean = model.resid_cov_, model.spread_mean_
    est = np.full(6, 0.5)
    assert mean.shape == (len(r),) and np.all(mean >= 0)
    np.testing.assert_array_equal(model._covariance(0.0, 1, est), r[0])  # never below R_k
    np.testing.assert_allclose(model._covariance(mean[1] + np.trace(r[1]), 2, est), 2 * r[1])
    np.testing.assert_array_equal(model._covariance(0.0, 9, est), r[-1])  # past max_len
    obs = model.observe(synthetic[0][0])
    assert np.trace(obs.cov) >= np.trace(r[0]) - 1e-12
    # a point latent has no spread; a wider one than in training widens the covariance
    lat = obs.latent[0][None]
    assert model._spread_trace(lat, np.zeros_like(lat))[0] == pytest.approx(0.0, abs=1e-12)
    wide = model._spread_trace(lat, np.full_like(lat, 25.0))[0]
    np.testing.assert_allclose(model._covariance(wide, 1, est),
                               r[0] * (1 + max(0.0, wide - mean[0]) / np.trace(r[0])))


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["group-vae", "latent-filter"])
def test_calibrated_covariance_grows_with_the_distance_to_a_label(fitted, synthetic, kind):
    import copy

    assert fitted[kind].uncertainty == "residual"  # the default
    model = copy.copy(fitted[kind])  # the calibration is fitted either way
    model.uncertainty = "calibrated"
    assert model.cov_scale_.shape == (len(model.resid_cov_), 2)
    assert np.all(model.cov_scale_[:, 0] >= 1e-4) and np.all(model.cov_scale_[:, 1] >= 0)
    obs = model.observe_sequence(synthetic[0][:2])
    for k, o in enumerate(obs):
        c0, c1 = model.cov_scale_[k]
        delta = np.min(np.linalg.norm(model.prototypes_ - o.mean, axis=1))
        np.testing.assert_allclose(o.cov, (c0 + c1 * delta**2) * np.eye(6), rtol=1e-12)
    with pytest.raises(InvalidInputError, match="uncertainty"):
        type(model)(uncertainty="guess", **TINY).fit(*synthetic)


@pytest.mark.slow
def test_kalman_variance_falls_with_probes(fitted, synthetic):
    model = fitted["kalman"]
    obs = model.observe_sequence(synthetic[0][:2])
    assert np.all(obs[1].latent[1] < obs[0].latent[1])


@pytest.fixture(scope="module")
def default_fit(synthetic):
    """``cls(**TINY)`` fitted on the first 24 probes, once per class and module (each
    test that needs a second model fits its own)."""
    recs, y, groups = synthetic
    fits = {}

    def fit(cls):
        if cls not in fits:
            fits[cls] = cls(**TINY).fit(recs[:24], y[:24], groups[:24])
        return fits[cls]

    return fit


@pytest.mark.slow
@pytest.mark.parametrize("cls", [GroupVAEPerceiver, LatentFilterPerceiver])
def test_the_same_seed_gives_bit_identical_models(synthetic, default_fit, cls):
    recs, y, groups = synthetic
    a = cls(**TINY).fit(recs[:24], y[:24], groups[:24])
    b = default_fit(cls)  # another fit of the same settings and seed
    assert a.loss_history_ == b.loss_history_
    oa, ob = a.observe(recs[0]), b.observe(recs[0])
    np.testing.assert_array_equal(oa.mean, ob.mean)
    np.testing.assert_array_equal(oa.cov, ob.cov)


@pytest.mark.slow
@pytest.mark.parametrize("cls", [GroupVAEPerceiver, LatentFilterPerceiver])
def test_auto_device_trains_where_torch_says_and_the_cpu_model_is_the_same(synthetic,
                                                                          default_fit, cls):
    import torch

    recs, y, groups = synthetic
    auto = default_fit(cls)  # device "auto", the default
    assert auto.device == "auto"
    assert auto.device_ == ("cuda" if torch.cuda.is_available() else "cpu")
    assert all(p.device.type == "cpu" for p in auto.model_.parameters())  # observes there
    cpu = cls(device="cpu", **TINY).fit(recs[:24], y[:24], groups[:24])
    assert cpu.device_ == "cpu" and cpu._token() == auto._token()
    if auto.device_ == "cpu":
        assert auto.loss_history_ == cpu.loss_history_
        np.testing.assert_array_equal(auto.observe(recs[0]).mean, cpu.observe(recs[0]).mean)


def test_a_device_torch_cannot_use_is_refused_by_name(synthetic):
    import torch

    recs, y, groups = synthetic
    with pytest.raises(InvalidInputError, match=r"device must be 'auto', 'cpu'.*'gpu'"):
        GroupVAEPerceiver(device="gpu", **TINY).fit(recs[:24], y[:24], groups[:24])
    if not torch.cuda.is_available():
        with pytest.raises(InvalidInputError, match="device 'cuda:0': torch sees no CUDA"):
            GroupVAEPerceiver(device="cuda:0", **TINY).fit(recs[:24], y[:24], groups[:24])


@pytest.mark.slow
@pytest.mark.parametrize("cls", [GroupVAEPerceiver, LatentFilterPerceiver])
def test_latent_perceivers_are_scikit_learn_estimators(fitted, cls):
    from sklearn.base import clone

    m = cls(**TINY)
    twin = clone(m)
    assert twin is not m and twin.get_params(deep=True) == m.get_params() and \
        twin.get_params()["epochs"] == TINY["epochs"]
    assert m.set_params(seed=7) is m and m.seed == 7
    with pytest.raises(ValueError, match="Invalid parameter"):
        m.set_params(no_such=1)
    # a clone of a fitted model is unfitted, with the same settings
    kind = "group-vae" if cls is GroupVAEPerceiver else "latent-filter"
    fresh = clone(fitted[kind])
    assert fresh.get_params() == fitted[kind].get_params() and not hasattr(fresh, "head_")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["group-vae", "latent-filter"])
def test_checkpoint_and_pickle_round_trips(fitted, synthetic, kind, tmp_path):
    model = fitted[kind]
    path = tmp_path / "model.pt"
    model.save(path)
    for other in (load_perceiver(path), type(model).load(path),
                  pickle.loads(pickle.dumps(model))):
        assert type(other) is type(model) and other.get_params() == model.get_params()
        for r in synthetic[0][:2]:
            np.testing.assert_array_equal(other.observe(r).mean, model.observe(r).mean)
            np.testing.assert_array_equal(other.observe(r).cov, model.observe(r).cov)
            # the out-of-distribution check travels with the model
            assert other.observe(r).meta == model.observe(r).meta != {}


@pytest.mark.slow
def test_checkpoint_mismatches_raise_clear_errors(fitted, synthetic, tmp_path):
    import copy

    path = tmp_path / "lf.pt"
    fitted["latent-filter"].save(path)
    with pytest.raises(CheckpointError, match="holds a 'latent-filter' model"):
        GroupVAEPerceiver.load(path)
    ck = torch.load(path, weights_only=True)
    del ck["params"]["y_evidence"]  # written before the option: trained as before it
    torch.save(ck, path)
    assert load_perceiver(path).y_evidence == "current"
    assert fitted["latent-filter"].y_evidence == "prefix"
    # written before the calibrated covariance: loads with the residual one it had
    del ck["params"]["uncertainty"]
    del ck["arrays"]["cov_scale"], ck["arrays"]["prototypes"]
    torch.save(ck, path)
    old = load_perceiver(path)
    assert old.uncertainty == "residual"
    ref = copy.copy(fitted["latent-filter"])
    ref.uncertainty = "residual"
    np.testing.assert_array_equal(old.observe(synthetic[0][0]).cov,
                                  ref.observe(synthetic[0][0]).cov)
    ck["params"]["uncertainty"] = "calibrated"  # claims a calibration it does not hold
    torch.save(ck, path)
    with pytest.raises(CheckpointError, match="no calibrated covariance"):
        load_perceiver(path)
    del ck["params"]["uncertainty"]
    ck["params"]["z_dim"] = 7  # weights no longer fit the model the parameters describe
    torch.save(ck, path)
    with pytest.raises(CheckpointError, match="does not match"):
        load_perceiver(path)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_perceiver(tmp_path / "junk.pt")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_perceiver(tmp_path / "missing.pt")


@pytest.mark.slow
def test_errors_name_the_parameter_or_the_context(fitted, synthetic):
    recs, y, groups = synthetic
    with pytest.raises(NotFittedError):
        GroupVAEPerceiver().observe(recs[0])
    with pytest.raises(ParameterRangeError, match="length"):
        GroupVAEPerceiver(length=MIN_LENGTH - 1).fit(recs, y, groups)
    with pytest.raises(ParameterRangeError, match="epochs"):
        LatentFilterPerceiver(epochs=0).fit(recs, y, groups)
    with pytest.raises(InvalidInputError, match="accumulate"):
        GroupVAEPerceiver(accumulate="mean").fit(recs, y, groups)
    with pytest.raises(InvalidInputError, match="y_evidence"):
        LatentFilterPerceiver(y_evidence="all").fit(recs, y, groups)
    with pytest.raises(InvalidInputError, match="context must be"):
        fitted["group-vae"].observe(recs[1], context=fitted["latent-filter"].observe(recs[0]))
    with pytest.raises(InvalidInputError, match="objects"):
        GroupVAEPerceiver(**TINY).fit(recs[:4], y[:4], groups[:4])


@pytest.mark.slow
def test_steps_no_sequence_reaches_keep_the_last_residual_covariance(fitted):
    # two actions: no sequence has a third or fourth probe
    model = fitted["group-vae"]
    assert len(model.resid_cov_) == 4
    np.testing.assert_array_equal(model.resid_cov_[2], model.resid_cov_[1])
    np.testing.assert_array_equal(model.resid_cov_[3], model.resid_cov_[1])


@pytest.mark.slow
def test_a_context_from_another_model_or_accumulation_is_refused(fitted, synthetic):
    rec = synthetic[0][0]
    with pytest.raises(InvalidInputError, match="same fitted model"):
        fitted["group-vae"].observe(rec, context=fitted["kalman"].observe(rec))


@pytest.mark.slow
def test_damaged_checkpoints_and_numpy_parameters(fitted, synthetic, tmp_path):
    recs, y, groups = synthetic
    model = GroupVAEPerceiver(seed=np.int64(3), **TINY).fit(recs, y, groups)
    path = tmp_path / "np.pt"
    model.save(path)  # numpy-typed parameters still load with weights_only
    assert load_perceiver(path).get_params()["seed"] == 3
    ck = torch.load(path, weights_only=True)
    del ck["head"]
    torch.save(ck, path)
    with pytest.raises(CheckpointError, match="incomplete or damaged"):
        load_perceiver(path)
    fitted["group-vae"].save(path)
    ck = torch.load(path, weights_only=True)
    ck["params"]["beta_nll"] = -1.0
    torch.save(ck, path)
    with pytest.raises(CheckpointError, match="beta_nll"):
        load_perceiver(path)


def test_non_finite_weights_are_refused(synthetic):
    recs, y, groups = synthetic
    with pytest.raises(ParameterRangeError, match="beta_end"):
        LatentFilterPerceiver(beta_end=float("nan"), **TINY).fit(recs, y, groups)


@pytest.mark.slow
@pytest.mark.parametrize("cls", [GroupVAEPerceiver, LatentFilterPerceiver])
def test_a_property_space_of_its_own_in_its_units(fitted, synthetic, cls, tmp_path):
    from beliefplan.properties import PropertySpace

    recs, y, groups = synthetic
    # two of the six labels, in newtons on [0, 4] (x 4: a power of two normalizes back
    # exactly, so the model is the one trained on those two [0, 1] columns)
    space = PropertySpace(["hardness_n", "adhesion_n"], low=0.0, high=4.0, units="N")
    model = cls(**TINY, properties=space).fit(recs, 4.0 * y[:, [0, 5]], groups)
    obs = model.observe(recs[0])
    assert obs.mean.shape == (2,) and obs.cov.shape == (2, 2)
    assert np.all((obs.mean >= 0.0) & (obs.mean <= 4.0))
    assert model.properties_ == space
    # out-of-fold head estimates, unclipped as before (categories are discovered from them)
    assert all(est.shape == (len(idx), 2) for est, idx in
               zip(model.oof_.values(), model.oof_index_.values(), strict=True))
    # the head learned the labels: its estimates sit nearer their own object's label
    # than the labels' spread (the tiny model of the other tests reaches this too)
    est = np.array([model.observe(r).mean for r in recs])
    assert np.sqrt(np.mean((est - 4.0 * y[:, [0, 5]]) ** 2)) < np.std(4.0 * y[:, [0, 5]])
    for act, idx in model.oof_index_.items():  # the head's out-of-fold error, in newtons
        rmse = np.sqrt(np.mean((model.oof_[act] - 4.0 * y[idx][:, [0, 5]]) ** 2, axis=0))
        np.testing.assert_allclose(model.cv_rmse_[act], rmse, rtol=1e-5)
        np.testing.assert_allclose(model.cv_nrmse_per_property_[act], rmse / 4.0, rtol=1e-5)
    path = tmp_path / "model.pt"
    model.save(path)
    back = load_perceiver(path)
    assert back.cv_rmse_.keys() == model.cv_rmse_.keys()
    assert back.properties_ == space and back.get_params()["properties"] == space
    np.testing.assert_array_equal(back.observe(recs[1]).mean, model.observe(recs[1]).mean)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(model)).observe(recs[1]).cov,
                                  model.observe(recs[1]).cov)


def _held_out_objects(n, seed):
    """``n`` more objects of the synthetic classes, never trained on."""
    rng = np.random.default_rng(seed)
    protos = np.array([[0.2, 0.5, 0.8, 0.4, 0.3, 0.1], [0.8, 0.2, 0.3, 0.6, 0.7, 0.2],
                       [0.5, 0.7, 0.5, 0.2, 0.1, 0.9]])
    return [_recording(rng, np.clip(protos[i % 3] + 0.03 * rng.standard_normal(6), 0, 1), a)
            for i in range(n) for a in ("press", "slide")]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["group-vae", "latent-filter"])
def test_recordings_unlike_the_training_data_are_flagged(fitted, kind):
    import warnings

    from beliefplan.errors import OutOfDistributionWarning
    from beliefplan.perception.feature_spread import OOD_MARGIN

    model = fitted[kind]
    assert set(model.feature_spread_) == {"press", "slide"}
    # 100 objects never trained on (200 probes): the distances are the signals', the same
    # for both backends; measured median 0.74, one probe of 200 at 1.51 (the largest of a
    # training fold, which sets 1, is one of 30 objects)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfDistributionWarning)
        held = [model.observe(r).meta for r in _held_out_objects(100, seed=11)]
    dist = np.array([m["feature_distance"] for m in held])
    assert np.median(dist) < 0.85
    assert sum(m["out_of_distribution"] for m in held) <= 2
    n = 250
    rng = np.random.default_rng(3)
    for a in ("press", "slide"):
        unlike = {"all-zero": np.zeros((n, len(CHANNELS))),
                  "white noise": rng.normal(size=(n, len(CHANNELS)))}
        for what, data in unlike.items():
            rec = HapticRecording(data, CHANNELS, 100.0, a, {"speed": 0.02})
            with pytest.warns(OutOfDistributionWarning, match=rf"^a recording of action "
                                                              rf"'{a}' lies far outside"):
                first = model.observe(rec)
            # measured: all zeros 3.7-6.3, white noise 209-546
            assert first.meta["feature_distance"] > 2 * OOD_MARGIN, what
            assert first.meta["out_of_distribution"] is True, what
            assert first.meta["feature_distance_limit"] == OOD_MARGIN
