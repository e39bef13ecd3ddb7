"""Independent proof of the information model: GTSAM's marginals equal the blocks of H(Phi)^-1.

The same linear-Gaussian problem is built as a GTSAM factor graph straight from the scene's
raw quantities (trajectories, cameras, landmarks, noise), without any of netfeat's
information-matrix code:

* one Point3 variable ``x(N k + i)`` per robot ``i`` and horizon step ``k``, and one Point3
  ``l(f)`` per selected landmark ``f``: the landmark stays a variable, so GTSAM marginalises it
  by its own elimination, where netfeat uses the Schur complement of eq. Hf_mat;
* the motion prior (eq. robot_dynamics_lin_ith, eq. team_initial_info_mat): a prior on the
  first states with covariance ``Sigma_t`` and a factor ``x_k - A x_{k-1}`` with covariance
  ``Lambda`` for each step (``PriorFactorPoint3`` / ``BetweenFactorPoint3`` when ``Sigma_t``
  is block diagonal and ``A = I``, otherwise a linear ``CustomFactor`` over the whole team);
* the relative measurements (eq. relative_meas): ``x_i - x_j`` with information ``w_ij I_3``
  (eq. team_relative_meas_info_mat), as ``BetweenFactorPoint3``;
* every observation of a selected landmark (eq. noisy_vision_model_ith_alt):
  ``U R^T (x - y)`` with noise ``sigma_i``.  ``U = skew(u)`` has rank 2 (it kills the bearing
  ``u``), so the default factor keeps the **two rows of ``U R^T`` expressed in an orthonormal
  basis of the plane orthogonal to the bearing**, ``Q^T U R^T`` with ``Q`` (3 x 2) spanning
  ``range(U)``, and an isotropic 2-D noise model of standard deviation ``sigma_i``.  Since
  ``U^T Q Q^T U = U^T U`` this carries exactly the information ``sigma^-2 R U^T U R^T`` of the
  3-row model.  The literal rank-deficient 3-row factor (isotropic 3-D noise) is checked too.

The graph is linear, so ``gtsam.Marginals`` of the ``NonlinearFactorGraph`` linearised at the
true values is exact; it must match ``inv(problem.information(selected))`` to 1e-8 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

import netfeat as nf

gtsam = pytest.importorskip("gtsam")

#: The cross-check tolerance of the issue: GTSAM and netfeat agree to 1e-8 relative.
RTOL = 1e-8


def _x(N: int, k: int, i: int) -> int:
    return gtsam.symbol("x", N * k + i)


def _l(f: int) -> int:
    return gtsam.symbol("l", f)


def _skew(u: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def _linear_factor(noise, keys: list[int], jacobians: list[np.ndarray], values) -> "gtsam.CustomFactor":
    """A linear factor ``sum_j J_j v_j - b`` with ``b`` chosen so that the residual is zero at ``values``."""
    b = sum(J @ values.atPoint3(k) for k, J in zip(keys, jacobians))

    def error(this, v, H):
        if H is not None:
            for j, J in enumerate(jacobians):
                H[j] = J
        return sum(J @ v.atPoint3(k) for k, J in zip(keys, jacobians)) - b

    return gtsam.CustomFactor(noise, keys, error)


def _is_block_diagonal(S: np.ndarray, N: int) -> bool:
    mask = np.kron(np.eye(N), np.ones((3, 3))) == 0
    return not np.any(S[mask])


def _camera_jacobians(scene: nf.Scene, landmark: int, rows: str):
    """``(k, i, J, d)`` for each observation: the vision Jacobian w.r.t. ``x`` (``-J`` w.r.t. ``y``)."""
    N = scene.robots
    sig = np.broadcast_to(np.asarray(scene.sigma_vision, dtype=float), (N,))
    y = scene.landmarks[landmark]
    for k, i in zip(*np.nonzero(scene.visible[landmark])):
        R = scene.camera_rotation[k, i]  # world from camera, R_tau^i R_c^i
        centre = scene.positions[k, i] + R @ scene.camera_offset[i]
        u = R.T @ (y - centre)
        u /= np.linalg.norm(u)  # unit bearing in the camera frame
        U = _skew(u)
        if rows == "projected":
            W, s, _ = np.linalg.svd(U)
            assert s[2] < 1e-12 * s[0]  # U has rank 2; W[:, :2] spans its range, the plane orthogonal to u
            J = W[:, :2].T @ U @ R.T
        else:
            J = U @ R.T
        yield int(k), int(i), J, sig[i]


def gtsam_graph(scene: nf.Scene, landmark_ids, rows: str = "projected"):
    """The factor graph of the scene with the landmarks ``landmark_ids`` observed, and the true values."""
    N, M = scene.robots, scene.horizon
    A = np.asarray(scene.transition, dtype=float)
    S0 = np.asarray(scene.initial_covariance, dtype=float)
    lam = np.asarray(scene.process_noise, dtype=float)
    Q = np.kron(np.eye(N), lam) if lam.shape == (3, 3) else lam
    values = gtsam.Values()
    for k in range(M + 1):
        for i in range(N):
            values.insertPoint3(_x(N, k, i), scene.positions[k, i])
    for f in landmark_ids:
        values.insertPoint3(_l(f), scene.landmarks[f])
    graph = gtsam.NonlinearFactorGraph()

    # Motion prior: x_0 ~ N(mu, Sigma_t), x_k = A x_{k-1} + delta, delta ~ N(0, Q).
    first = [_x(N, 0, i) for i in range(N)]
    if _is_block_diagonal(S0, N):
        for i, key in enumerate(first):
            cov = S0[3 * i:3 * i + 3, 3 * i:3 * i + 3]
            graph.add(gtsam.PriorFactorPoint3(key, scene.positions[0, i], gtsam.noiseModel.Gaussian.Covariance(cov)))
    else:
        E = [np.eye(3 * N)[:, 3 * i:3 * i + 3] for i in range(N)]  # x_0^i -> team vector
        graph.add(_linear_factor(gtsam.noiseModel.Gaussian.Covariance(S0), first, E, values))
    per_robot = _is_block_diagonal(Q, N) and np.array_equal(A, np.eye(3))
    for k in range(1, M + 1):
        if per_robot:
            for i in range(N):
                step = scene.positions[k, i] - scene.positions[k - 1, i]
                cov = Q[3 * i:3 * i + 3, 3 * i:3 * i + 3]
                graph.add(gtsam.BetweenFactorPoint3(_x(N, k - 1, i), _x(N, k, i), step,
                                                    gtsam.noiseModel.Gaussian.Covariance(cov)))
        else:
            keys, jac = [], []
            for i in range(N):
                rows_i = np.zeros((3 * N, 3))
                rows_i[3 * i:3 * i + 3] = -A
                keys += [_x(N, k - 1, i), _x(N, k, i)]
                jac += [rows_i, np.eye(3 * N)[:, 3 * i:3 * i + 3]]
            graph.add(_linear_factor(gtsam.noiseModel.Gaussian.Covariance(Q), keys, jac, values))

    # Relative measurements x_i - x_j with information w_ij I_3 (w_ij = alpha exp(-beta d_ij)).
    for k in range(M + 1):
        p = scene.positions[k]
        for i in range(N):
            for j in range(i + 1, N):
                if scene.network_weights is not None:
                    w = float(scene.network_weights[k, i, j])
                else:
                    w = scene.alpha * np.exp(-scene.beta * np.linalg.norm(p[i] - p[j]))
                if w > 0:
                    graph.add(gtsam.BetweenFactorPoint3(_x(N, k, j), _x(N, k, i), p[i] - p[j],
                                                        gtsam.noiseModel.Isotropic.Precision(3, w)))

    # Vision: U R^T (x - y) + eta, eta ~ N(0, sigma_i^2), landmark y as a variable.
    for f in landmark_ids:
        for k, i, J, sigma in _camera_jacobians(scene, f, rows):
            noise = gtsam.noiseModel.Isotropic.Sigma(J.shape[0], sigma)
            graph.add(_linear_factor(noise, [_x(N, k, i), _l(f)], [J, -J], values))
    return graph, values


def assert_marginals_match(scene: nf.Scene, problem: nf.Problem, selected, rows: str = "projected") -> None:
    """GTSAM's marginal and joint covariances of the robot states equal the blocks of H(Phi)^-1."""
    selected = np.asarray(selected, dtype=np.int64)
    graph, values = gtsam_graph(scene, [int(f) for f in problem.features.ids[selected]], rows)
    marginals = gtsam.Marginals(graph, values)
    C = np.linalg.inv(problem.information(selected))
    C = 0.5 * (C + C.T)
    N, M = scene.robots, scene.horizon
    keys = [_x(N, k, i) for k in range(M + 1) for i in range(N)]  # netfeat's time-major state order
    for k in range(M + 1):
        for i in range(N):
            S = slice(3 * (N * k + i), 3 * (N * k + i) + 3)
            got = marginals.marginalCovariance(_x(N, k, i))
            rel = np.linalg.norm(got - C[S, S]) / np.linalg.norm(C[S, S])
            assert rel <= RTOL, f"robot {i}, step {k}: marginal covariance differs by {rel:.2e} relative"
    joint = marginals.jointMarginalCovariance(keys)
    full = joint.fullMatrix()
    rel = np.max(np.abs(full - C)) / np.max(np.abs(C))
    assert rel <= RTOL, f"joint covariance of all robot states differs by {rel:.2e} relative"
    a, b = keys[1], keys[-1]  # the block accessor agrees with the full matrix's layout
    np.testing.assert_allclose(joint.at(a, b), C[3:6, -3:], rtol=0, atol=RTOL * np.max(np.abs(C)))


@pytest.fixture(scope="module")
def scene() -> nf.Scene:
    return nf.random_scene(robots=3, horizon=4, landmarks=40, rng=0)


@pytest.fixture(scope="module")
def problem(scene) -> nf.Problem:
    p = scene.build_problem()
    assert p.m >= 8
    return p


@pytest.mark.parametrize("rows", ["projected", "rank-deficient"])
def test_greedy_selection(scene, problem, rows):
    sel = nf.select(problem, "greedy", budget=5)
    assert_marginals_match(scene, problem, sel.selected, rows)


def test_prior_only_and_all_candidates(scene, problem):
    assert_marginals_match(scene, problem, [])  # H_tilde alone: motion prior and network
    assert_marginals_match(scene, problem, np.arange(problem.m))  # H(Theta)


def test_one_feature_at_a_time(scene, problem):
    for f in range(0, problem.m, 3):
        assert_marginals_match(scene, problem, [f])


def test_general_model_offsets_full_covariances_and_dynamics():
    """Camera offsets, per-robot sigma, a full Sigma_t and process covariance, A != I, beta = 0."""
    g = np.random.default_rng(11)
    base = nf.random_scene(robots=3, horizon=3, landmarks=40, rng=3)
    N = base.robots
    B = g.normal(size=(3 * N, 3 * N))
    A = np.eye(3) + 0.1 * g.normal(size=(3, 3))
    scene = nf.Scene(
        positions=base.positions, camera_rotation=base.camera_rotation,
        camera_offset=g.normal(0, 0.2, (N, 3)), landmarks=base.landmarks,
        sigma_vision=np.array([0.03, 0.05, 0.08]),
        initial_covariance=0.01 * (B @ B.T / (3 * N) + np.eye(3 * N)),
        process_noise=0.002 * (np.eye(3 * N) + 0.3 * np.kron(np.ones((N, N)) / N, np.eye(3))),
        transition=A, alpha=0.5, beta=0.0, fov_deg=base.fov_deg, max_range=base.max_range,
    )
    problem = scene.build_problem()
    assert problem.m >= 5
    assert_marginals_match(scene, problem, np.arange(0, problem.m, 2))


def test_user_network_weights():
    base = nf.random_scene(robots=3, horizon=3, landmarks=30, rng=5)
    W = np.zeros((base.horizon + 1, 3, 3))
    W[:, 0, 1] = W[:, 1, 0] = [2.0, 0.0, 1.0, 3.0]  # a link that comes and goes
    base.network_weights = W
    problem = base.build_problem()
    assert_marginals_match(base, problem, np.arange(problem.m))


def test_one_step_of_the_paper_scenario():
    paper = pytest.importorskip("netfeat.scenarios.paper")
    sc = paper.PaperScenario()
    landmarks = paper.paper_landmarks(sc)
    t = 0
    current = paper.reference_positions(sc, [t])[0]
    covariance = sc.initial_std**2 * np.eye(3 * sc.robots)
    scene = paper.window_scene(sc, t, current, covariance, landmarks)
    problem = scene.build_problem()
    assert problem.n == 3 * sc.robots * (sc.horizon + 1)
    sel = nf.select(problem, "leverage", budget=min(sc.budget, problem.m), rng=sc.seed)
    assert_marginals_match(scene, problem, sel.selected)
