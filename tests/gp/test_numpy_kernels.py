"""teachable.gp.numpy_kernels against scikit-learn's kernels (the oracle): the same matrices,
gradients, log-hyperparameters, bounds, names and printed form, and skills that fit and
predict the same numbers with either family."""

import subprocess
import sys

import numpy as np
import pytest
from sklearn.gaussian_process import kernels as sk

from teachable import Skill
from teachable.gp import numpy_kernels as nk
from teachable.gp.kernels import kernel_from_dict, kernel_to_dict, squared_exponential

TREES = {
    "amplitude * RBF": lambda k: k.ConstantKernel(2.0) * k.RBF(0.7),
    "ARD": lambda k: k.ConstantKernel(0.5, (1e-3, 1e3)) * k.RBF([0.5, 2.0, 1.5], (1e-2, 1e2)),
    "fixed amplitude": lambda k: k.ConstantKernel(1.0, "fixed") * k.RBF([1.0, 3.0]),
    "all fixed": lambda k: k.ConstantKernel(1.0, "fixed") * k.RBF(4.0, "fixed"),
    "with white noise": lambda k: (k.ConstantKernel(1.0) * k.RBF([1.0, 1.0, 1.0])
                                   + k.WhiteKernel(0.1, (1e-6, 1e1))),
    "number times kernel": lambda k: 3.0 * k.RBF(1.2) + 0.5,
}


def n_dims_of(name: str) -> int:
    return {"ARD": 3, "fixed amplitude": 2, "with white noise": 3}.get(name, 3)


@pytest.mark.parametrize("name", TREES)
def test_every_kernel_computes_what_scikit_learn_computes(name):
    ours, theirs = TREES[name](nk), TREES[name](sk)
    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(7, n_dims_of(name))), rng.normal(size=(4, n_dims_of(name)))
    np.testing.assert_array_equal(ours(X), theirs(X))
    np.testing.assert_array_equal(ours(X, Y), theirs(X, Y))
    np.testing.assert_array_equal(ours.diag(X), theirs.diag(X))
    K, gradient = ours(X, eval_gradient=True)
    K_sk, gradient_sk = theirs(X, eval_gradient=True)
    np.testing.assert_array_equal(K, K_sk)
    np.testing.assert_array_equal(gradient, gradient_sk)
    np.testing.assert_array_equal(ours.theta, theirs.theta)
    np.testing.assert_array_equal(ours.bounds, theirs.bounds)
    assert ours.n_dims == theirs.n_dims
    assert repr(ours) == repr(theirs)
    assert ([(h.name, h.n_elements, h.fixed) for h in ours.hyperparameters]
            == [(h.name, h.n_elements, h.fixed) for h in theirs.hyperparameters])
    assert sorted(ours.get_params()) == sorted(theirs.get_params())
    theta = ours.theta + 0.3
    np.testing.assert_array_equal(ours.clone_with_theta(theta)(X),
                                  theirs.clone_with_theta(theta)(X))
    assert ours.to_sklearn() == theirs
    np.testing.assert_allclose(ours.clone_with_theta(ours.theta).theta, ours.theta, atol=1e-15)
    assert ours != ours.clone_with_theta(theta) or ours.n_dims == 0


def test_set_params_reaches_inner_kernels_and_refuses_unknown_names():
    kernel = nk.ConstantKernel(2.0) * nk.RBF([1.0, 2.0])
    kernel.set_params(k1__constant_value=1.0, k1__constant_value_bounds="fixed",
                      k2__length_scale=np.array([3.0, 4.0]))
    reference = sk.ConstantKernel(1.0, "fixed") * sk.RBF([3.0, 4.0])
    assert kernel.to_sklearn() == reference
    np.testing.assert_array_equal(kernel.theta, reference.theta)
    with pytest.raises(ValueError, match="k3"):
        kernel.set_params(k3__length_scale=1.0)
    with pytest.raises(ValueError, match="same number of dimensions"):
        nk.RBF([1.0, 2.0])(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="Gradient can only be evaluated when Y is None"):
        nk.RBF(1.0)(np.zeros((3, 1)), np.zeros((2, 1)), eval_gradient=True)


@pytest.mark.parametrize("normalize", [False, True])
def test_a_skill_fits_and_predicts_the_same_with_either_family(normalize):
    rng = np.random.default_rng(3)
    contexts = rng.uniform(-1, 1, (9, 2))
    phase = np.linspace(0, 1, 30)[:, None]
    paths = [np.hstack([np.sin(3 * phase + c[0]), phase * c[1] + 0.01 * rng.normal(size=(30, 1))])
             for c in contexts]
    skills = []
    for family in (nk, sk):
        skill = Skill(n_basis=6, n_steps=30, normalize=normalize,
                      weight_covariance="learned" if normalize else "isotropic",
                      kernel=family.ConstantKernel(1.0) * family.RBF(np.ones(2)))
        for context, path in zip(contexts, paths, strict=True):
            skill.add_demonstration(context, path)
        skill.fit_hyperparameters(n_restarts=1, random_state=0)
        skills.append(skill)
    ours, theirs = skills
    np.testing.assert_allclose(ours.kernel_.theta, theirs.kernel_.theta, rtol=1e-9)
    assert ours.noise_ == pytest.approx(theirs.noise_, rel=1e-9)
    query = np.array([0.2, -0.3])
    np.testing.assert_allclose(ours.predict(query).mean, theirs.predict(query).mean, rtol=1e-9)
    np.testing.assert_allclose(ours.predict(query).variance, theirs.predict(query).variance,
                               rtol=1e-9)


def test_descriptions_name_their_family_and_rebuild_it():
    ours = squared_exponential(2.0, [1.0, 3.0])
    description = kernel_to_dict(ours)
    assert description["library"] == "teachable"
    rebuilt = kernel_from_dict(description)
    assert isinstance(rebuilt, nk.Product) and rebuilt == ours
    theirs = kernel_from_dict(kernel_to_dict(ours.to_sklearn()))
    assert isinstance(theirs, sk.Product) and theirs == ours.to_sklearn()
    assert "library" not in kernel_to_dict(ours.to_sklearn())
    with pytest.raises(ValueError, match="library"):
        kernel_from_dict({**description, "library": "pickle"})
    with pytest.raises(ValueError, match="Matern"):      # not one of this package's classes
        kernel_from_dict({"kernel": "Matern", "library": "teachable", "params": {}})


def test_the_command_line_starts_without_scikit_learn():
    """A skill, a store and the CLI's import and export paths import no scikit-learn (its
    import is most of a command's start-up)."""
    code = ("import sys, teachable.cli, teachable.store_cli, teachable.store, teachable.skill, "
            "teachable.robot_io.cli, teachable.robot_io.duration, teachable.robot_io.rosbag; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'sklearn', 'torch'}))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "[]"
