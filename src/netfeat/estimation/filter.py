"""An exact information filter for the team and the landmarks it tracks.

The joint state is ``[x_t; y_1; ...; y_L]``: the team's positions (3N) and the
positions of the landmarks currently tracked.  Everything is linear and Gaussian:

* motion ``x_{t+1} = A x_t + B u_t + delta``, ``delta ~ N(0, I_N (x) Lambda)``
  (eq. robot_dynamics_team): augment, then marginalise ``x_t`` (Schur complement);
* relative measurements ``xi_ij = x_i - x_j + zeta``, ``zeta ~ N(0, I_3 / w_ij)``
  (eq. relative_meas with ``P^-1 = W (x) I_3``);
* bearings ``z = J (x_i - y_f) + eta``, ``J = U R^T``, ``eta ~ N(0, sigma_i^2 I_3)``
  (eq. noisy_vision_model_ith_alt).

Landmarks are unknown: they enter with *no* prior (zero information) and are
marginalised out, with a pseudo-inverse Schur complement (exact for a flat prior:
a PSD matrix's off-diagonal block lies in the range of its diagonal block), when the
selection stops tracking them.  A landmark tracked again later enters as a new
unknown; that discards the tie between its two tracks, which loses information but
keeps the filter exactly consistent.  The team marginal ``N(mu_t, Sigma_t)`` is the
Schur complement over the tracked landmarks.

The nonlinear world (unit bearings with angular noise, :mod:`netfeat.estimation.measurements`)
makes it an *extended* information filter: :meth:`TeamFilter.update_unit_bearings` linearises
each bearing's tangent-plane residual at the current estimate (robots: the team mean; landmarks:
see :meth:`TeamFilter.linearization_point`) and fuses the linearised measurement.  Everything
else stays linear.
"""

from __future__ import annotations

import numpy as np

from .measurements import (
    MIN_PARALLAX_RATIO,
    PARALLAX_SIGMAS,
    bearing_residual,
    bearing_weight,
    initial_point,
    parallax_ratio,
)

__all__ = ["TeamFilter"]

#: Eigenvalues below ``PINV_RTOL * lambda_max`` of a landmark block count as zero in the
#: pseudo-inverse: a landmark seen along one bearing only has an exactly null direction,
#: which rounding fills to about 1e-16 relative.
PINV_RTOL = 1e-10


#: Rule 1 of :meth:`TeamFilter.linearization_point` (the nonlinear world): a landmark's bearings are
#: linearised at the filter's own estimate only once the standard deviation of its depth from the
#: camera that saw it last, from the filter's joint covariance of ``y - c``, is at most this fraction
#: of that depth.  The joint covariance counts the robots' position uncertainty with its
#: correlations (only the *relative* position of camera and landmark matters) as well as the
#: angular noise.  A bearing's Jacobian scales with ``1 / d``, so a depth off by 10% (one
#: standard deviation) changes a linearised bearing's information by about 20%; a landmark at
#: 2 degrees of parallax with ``sigma_angle = 0.012`` has a depth std of about half its depth.
DEPTH_RTOL = 0.1


def _pinv_psd(A: np.ndarray) -> np.ndarray:
    if A.size == 0:
        return A
    w, V = np.linalg.eigh(0.5 * (A + A.T))
    keep = w > PINV_RTOL * max(float(w[-1]), np.finfo(float).tiny)
    return (V[:, keep] / w[keep]) @ V[:, keep].T


class TeamFilter:
    """Information filter over the team state and its tracked landmarks.

    Parameters
    ----------
    mean : (N, 3) float array
        Initial estimate ``mu_0``.
    covariance : (3N, 3N) float array
        Initial covariance ``Sigma_0``.
    """

    def __init__(self, mean: np.ndarray, covariance: np.ndarray):
        mean = np.asarray(mean, dtype=float)
        self.N = mean.shape[0]
        self.d = 3 * self.N
        Hx = np.linalg.inv(covariance)
        self.J = 0.5 * (Hx + Hx.T)  # joint information matrix
        self.h = self.J @ mean.ravel()  # joint information vector
        self.landmarks: list[int] = []  # ids of tracked landmarks, in state order
        # Extended filter only: rays (estimated camera centre, world direction) of the tracked
        # landmarks seen so far, and the planner-distance guess on the first ray.
        # Each ray also keeps the standard deviation of its camera centre at the time (the square root
        # of the largest eigenvalue of the robot's marginal covariance).
        self._rays: dict[int, list[tuple[np.ndarray, np.ndarray, float]]] = {}
        self._first_guess: dict[int, np.ndarray] = {}
        self._observer: dict[int, tuple[int, np.ndarray]] = {}  # landmark -> (robot, camera shift R x_c) of its last view

    # -- bookkeeping -----------------------------------------------------------
    def _slot(self, landmark: int) -> int:
        """State offset of a landmark, adding it with zero information if new."""
        try:
            return self.d + 3 * self.landmarks.index(landmark)
        except ValueError:
            self.landmarks.append(int(landmark))
            self.J = np.pad(self.J, ((0, 3), (0, 3)))
            self.h = np.pad(self.h, (0, 3))
            return self.d + 3 * (len(self.landmarks) - 1)

    def marginalize_landmarks(self, keep) -> None:
        """Marginalise every tracked landmark not in ``keep`` (flat-prior Schur complement).

        Parameters
        ----------
        keep : iterable of int
            Ids of the landmarks to go on tracking; the others are marginalised out of ``J`` and
            ``h`` (a pseudo-inverse where their block is singular) and their rays are forgotten.
        """
        keep = set(int(k) for k in keep)
        drop = [j for j, l in enumerate(self.landmarks) if l not in keep]
        if not drop:
            return
        idx_drop = np.concatenate([self.d + 3 * j + np.arange(3) for j in drop])
        mask = np.ones(len(self.h), dtype=bool)
        mask[idx_drop] = False
        idx_keep = np.flatnonzero(mask)
        Jkd = self.J[np.ix_(idx_keep, idx_drop)]
        P = _pinv_psd(self.J[np.ix_(idx_drop, idx_drop)])
        self.J = self.J[np.ix_(idx_keep, idx_keep)] - Jkd @ P @ Jkd.T
        self.J = 0.5 * (self.J + self.J.T)
        self.h = self.h[idx_keep] - Jkd @ (P @ self.h[idx_drop])
        self.landmarks = [l for j, l in enumerate(self.landmarks) if j not in set(drop)]
        for l in list(self._rays):
            if l not in keep:
                del self._rays[l]
                self._first_guess.pop(l, None)
        for l in list(self._observer):
            if l not in keep:
                del self._observer[l]

    # -- filter steps ----------------------------------------------------------
    def predict(self, control: np.ndarray, process_noise: np.ndarray, transition: np.ndarray | None = None) -> None:
        """Motion step ``x+ = A x + u + delta``: augment with ``x+`` and marginalise ``x``.

        Parameters
        ----------
        control : (N, 3) float array
            ``B u``: each robot's commanded displacement over the step.
        process_noise : (3N, 3N) float array
            The team's process-noise covariance ``Q`` (inverted here to the factor's information).
        transition : (3, 3) float array, optional
            ``A`` of one robot, applied to every robot (``kron(I_N, A)``); None for the identity.
        """
        d = self.d
        A = np.eye(d) if transition is None else np.kron(np.eye(self.N), transition)
        Qi = np.linalg.inv(process_noise)
        Qi = 0.5 * (Qi + Qi.T)
        u = np.asarray(control, dtype=float).ravel()
        # Joint over (x, x+, y): factor (x+ - A x - u)^T Qi (x+ - A x - u).
        Jxx = self.J[:d, :d] + A.T @ Qi @ A
        Jxp = -A.T @ Qi  # (x, x+)
        Jxy = self.J[:d, d:]
        hx = self.h[:d] - A.T @ Qi @ u
        hp = Qi @ u
        # Marginalise x: blocks over (x+, y).
        C = np.hstack([Jxp, Jxy])  # coupling of x with (x+, y)
        Jrest = np.zeros((len(self.h), len(self.h)))
        Jrest[:d, :d] = Qi
        Jrest[d:, d:] = self.J[d:, d:]
        L = np.linalg.cholesky(Jxx)
        W = np.linalg.solve(L, C)
        self.J = Jrest - W.T @ W
        self.J = 0.5 * (self.J + self.J.T)
        hrest = np.concatenate([hp, self.h[d:]])
        self.h = hrest - W.T @ np.linalg.solve(L, hx)

    def update_relative(self, weights: np.ndarray, measurements: dict[tuple[int, int], np.ndarray]) -> None:
        """Fuse ``xi_ij = x_i - x_j + zeta`` with information ``w_ij I_3`` for each measured pair.

        Each pair adds ``w_ij [I, -I; -I, I]`` to the ``(i, j)`` blocks of ``J`` and ``w_ij [xi; -xi]``
        to ``h``: one ``np.add.at`` each, entry by entry in the order of the pairs (the sums of a
        loop over them, bitwise).

        Parameters
        ----------
        weights : (N, N) float array
            ``w_ij``: the information weight of each pair (only the measured pairs' entries are read).
        measurements : dict of (int, int) to (3,) float array
            ``{(i, j): xi_ij}``, the measured ``x_i - x_j`` of each linked pair; empty: nothing is fused.
        """
        if not measurements:
            return
        ij = np.array(list(measurements), dtype=np.int64).reshape(-1, 2)
        xi = np.array(list(measurements.values()), dtype=float).reshape(-1, 3)
        w = np.asarray(weights, dtype=float)[ij[:, 0], ij[:, 1]]
        e = np.arange(3)
        first = 3 * ij  # (p, 2): first state index of robots i and j
        # Blocks (i, i), (i, j), (j, i), (j, j) of each pair with signs +, -, -, +; 3 x 3 entries each.
        r = first[:, [0, 0, 1, 1]][:, :, None, None] + e[:, None]
        c = first[:, [0, 1, 0, 1]][:, :, None, None] + e[None, :]
        vals = (np.array([1.0, -1.0, -1.0, 1.0])[None, :] * w[:, None])[:, :, None, None] * np.eye(3)
        np.add.at(self.J, (np.broadcast_to(r, vals.shape).ravel(), np.broadcast_to(c, vals.shape).ravel()), vals.ravel())
        wxi = w[:, None] * xi  # (p, 3)
        np.add.at(self.h, (first[:, :, None] + e).ravel(), np.stack([wxi, -wxi], axis=1).ravel())

    def update_bearing(self, robot: int, landmark: int, jacobian: np.ndarray, z: np.ndarray, sigma: float) -> None:
        """Fuse ``z = J (x_robot - y_landmark) + eta``, ``eta ~ N(0, sigma^2 I_3)``.

        Adds ``G = J^T J / sigma^2`` with signs ``[+, -; -, +]`` to the robot's and the landmark's
        blocks of ``J`` and ``g = J^T z / sigma^2`` (``+g``, ``-g``) to ``h``; a landmark seen for
        the first time gets a slot with a flat prior.

        Parameters
        ----------
        robot : int
            The observing robot, ``0 <= robot < N``.
        landmark : int
            The observed landmark's id.
        jacobian : (3, 3) float array
            ``J``: the linear bearing model (rank 2).
        z : (3,) float array
            The measured bearing.
        sigma : float
            The noise's standard deviation per component.
        """
        s = self._slot(landmark)
        a = 3 * robot
        G = jacobian.T @ jacobian / sigma**2
        g = jacobian.T @ z / sigma**2
        self.J[a:a + 3, a:a + 3] += G
        self.J[s:s + 3, s:s + 3] += G
        self.J[a:a + 3, s:s + 3] -= G
        self.J[s:s + 3, a:a + 3] -= G
        self.h[a:a + 3] += g
        self.h[s:s + 3] -= g

    def commit(self) -> None:
        """End of a time step (nothing to do for the filter; iSAM2 runs its update here)."""

    # -- extended filter (nonlinear world) ---------------------------------------
    def joint_mean(self) -> tuple[np.ndarray, dict[int, np.ndarray]]:
        """``(mu (N, 3), {landmark: y_hat (3,)})``: the team mean and the landmarks the filter determines.

        A tracked landmark counts as determined when its diagonal information block has
        ``lambda_min > MIN_PARALLAX_RATIO * lambda_max`` and, for a landmark seen by unit bearings,
        the standard deviation of its depth from its last camera is at most ``DEPTH_RTOL`` of that
        depth (from the joint covariance of ``y - c``, so the robots' uncertainty counts); the
        others are marginalised first (pseudo-inverse Schur complement), and the rest is solved jointly.

        Returns
        -------
        mu : (N, 3) float array
            The team's mean positions.
        determined : dict of int to (3,) float array
            ``{landmark: y_hat}`` for each tracked landmark the filter determines (the others are absent).
        """
        mu, det, _ = self._joint_solve()
        return mu, det

    def _joint_solve(self) -> tuple[np.ndarray, dict[int, np.ndarray], np.ndarray]:
        """:meth:`joint_mean` and the team's marginal covariance (3N, 3N)."""
        d = self.d
        cand = []
        for j in range(len(self.landmarks)):
            ev = np.linalg.eigvalsh(self.J[d + 3 * j:d + 3 * j + 3, d + 3 * j:d + 3 * j + 3])
            if ev[-1] > 0 and ev[0] > MIN_PARALLAX_RATIO * ev[-1]:
                cand.append(j)
        while True:
            s, S = self._reduced_solve(cand)
            ok = [j for k, j in enumerate(cand) if self._depth_known(j, k, s, S)]
            if len(ok) == len(cand):
                break
            cand = ok
        ids = [self.landmarks[j] for j in cand]
        return s[:d].reshape(self.N, 3), {l: s[d + 3 * k:d + 3 * k + 3] for k, l in enumerate(ids)}, S[:d, :d]

    def _reduced_solve(self, cand: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance over the team and the landmarks ``cand`` (the others marginalised)."""
        d = self.d
        keep = np.concatenate([np.arange(d)] + [d + 3 * j + np.arange(3) for j in cand])
        drop = np.setdiff1d(np.arange(len(self.h)), keep)
        J, h = self.J[np.ix_(keep, keep)], self.h[keep]
        if drop.size:
            Jkd = self.J[np.ix_(keep, drop)]
            P = _pinv_psd(self.J[np.ix_(drop, drop)])
            J = J - Jkd @ P @ Jkd.T
            h = h - Jkd @ (P @ self.h[drop])
        S = np.linalg.inv(0.5 * (J + J.T))
        S = 0.5 * (S + S.T)
        return S @ h, S

    def _depth_known(self, j: int, k: int, s: np.ndarray, S: np.ndarray) -> bool:
        """Rule 1's depth test for the ``k``-th kept landmark (state slot ``j``); True without unit bearings."""
        view = self._observer.get(self.landmarks[j])
        if view is None:
            return True
        i, shift = view
        y, x = slice(self.d + 3 * k, self.d + 3 * k + 3), slice(3 * i, 3 * i + 3)
        w = s[y] - s[x] - shift
        dist = float(np.linalg.norm(w))
        b = w / dist
        C = S[y, y] + S[x, x] - S[y, x] - S[x, y]  # Cov(y - c): the same entries as np.ix_ reads, by slices
        return bool(b @ C @ b <= (DEPTH_RTOL * dist) ** 2)

    def linearization_point(self, landmark: int, determined: dict[int, np.ndarray],
                            sigma_angle: float = 0.0) -> np.ndarray | None:
        """Where a landmark's bearings are linearised (the rule of the extended filter and of iSAM2).

        1. the estimator's own estimate, once its information determines the landmark and its
           depth is known to ``DEPTH_RTOL`` (:meth:`joint_mean`);
        2. before that, the triangulation of every ray it was seen along so far (from the
           estimated camera centres of each view), once they have parallax beyond the noise
           and the point lies in front of them (:func:`~netfeat.estimation.measurements.initial_point`),
           and the parallax also exceeds ``PARALLAX_SIGMAS (sigma_angle + sigma_c / d)``, with
           ``sigma_c`` the largest standard deviation of a camera centre when it saw the
           landmark and ``d`` the nearest camera's distance;
        3. before that (one view, or parallel rays), the point on its first ray at the
           distance of the robots' own map point (from the estimated camera centre; the loop gives
           a first bearing at the prior depth for a landmark it has no estimate of, never the truth).

        Parameters
        ----------
        landmark : int
            The landmark's id.
        determined : dict of int to (3,) float array
            The determined landmarks' estimates, as :meth:`joint_mean` returns them (rule 1).
        sigma_angle : float, optional
            Angular noise (radians) of the bearings, used by the parallax tests of rule 2.

        Returns
        -------
        (3,) float array or None
            The point, by the first rule that applies; None for a landmark with no ray and no first guess.
        """
        if landmark in determined:
            return determined[landmark]
        rays = self._rays.get(landmark, [])
        if len(rays) >= 2:
            c = np.array([r[0] for r in rays])
            b = np.array([r[1] for r in rays])
            y = initial_point(c, b, sigma_angle)
            if y is not None:
                # The parallax must also exceed what the camera centres' uncertainty moves a ray by.
                sigma = sigma_angle + max(r[2] for r in rays) / float(np.linalg.norm(y - c, axis=1).min())
                if parallax_ratio(b) >= (PARALLAX_SIGMAS * sigma) ** 2 / 4:
                    return y
        return self._first_guess.get(landmark)

    def update_unit_bearings(self, observations, sigma_angle: float, map_points: dict[int, np.ndarray],
                             camera_offset: np.ndarray | None = None) -> None:
        """Extended update with unit bearings ``m`` (camera frame) of one time step.

        Each residual ``e = B_m h(c, y)`` (:func:`~netfeat.estimation.measurements.bearing_residual`)
        is linearised at the estimate before this step's bearings (robots: the team mean;
        landmarks: :meth:`linearization_point`), ``e ~ e0 + H (s - s0)``, and fused as the linear
        measurement ``H s = H s0 - e0 + v``, ``v ~ N(0, sigma_angle^2 I_2)``.

        Parameters
        ----------
        observations : iterable of (robot, landmark, R (3, 3), m (3,))
            World-from-camera rotation and measured unit bearing of each observation.
        sigma_angle : float
            Angular noise (radians) per tangent-plane axis.
        map_points : dict[int, (3,) float array]
            The robots' own point of each observed landmark (their estimate, or its first bearing at a
            prior depth; never the truth): only its distance is used, rule 3.
        camera_offset : (N, 3) float array, optional
            Camera positions relative to the robots in the camera frame (zero by default).
        """
        observations = list(observations)
        if not observations:
            return
        mu, determined, cov = self._joint_solve()
        off = np.zeros((self.N, 3)) if camera_offset is None else np.asarray(camera_offset, dtype=float)
        # Record this step's rays first, so that views of one step can triangulate together.
        for i, l, R, m in observations:
            c = mu[i] + R @ off[i]
            b = R @ m
            self._observer[int(l)] = (int(i), R @ off[i])
            if l not in determined:
                sigma_c = float(np.sqrt(max(np.linalg.eigvalsh(cov[3 * i:3 * i + 3, 3 * i:3 * i + 3])[-1], 0.0)))
                self._rays.setdefault(int(l), []).append((c, b, sigma_c))
                if int(l) not in self._first_guess:
                    self._first_guess[int(l)] = c + b * float(np.linalg.norm(map_points[l] - c))
        lin: dict[int, np.ndarray] = {}
        for _, l, _, _ in observations:
            y0 = self.linearization_point(int(l), determined, sigma_angle)
            assert y0 is not None  # rule 3 always applies: the first guess was recorded above
            lin[int(l)] = y0
        w = bearing_weight(sigma_angle)  # 1 / sigma_angle^2, refused where it overflows
        for i, l, R, m in observations:
            y0 = lin[int(l)]
            e0, Hc, Hy = bearing_residual(mu[i] + R @ off[i], R, y0, m)
            s = self._slot(int(l))
            a = 3 * int(i)
            z = Hc @ mu[i] + Hy @ y0 - e0  # pseudo-measurement of H s
            for (r, Hr) in ((a, Hc), (s, Hy)):
                self.h[r:r + 3] += w * Hr.T @ z
                for (c_, Hc_) in ((a, Hc), (s, Hy)):
                    self.J[r:r + 3, c_:c_ + 3] += w * Hr.T @ Hc_

    def landmark_estimates(self, sigma_angle: float = 0.0) -> dict[int, tuple[np.ndarray | None, np.ndarray]]:
        """What the filter knows of each tracked landmark: ``{landmark: (point (3,) or None, Lambda_f (3, 3))}``.

        ``Lambda_f`` is the landmark's marginal information, the inverse of its block of the joint
        covariance (the Schur complement of its block of ``J`` against the team and the other
        landmarks), PSD and (to 1e-10 relative) singular along a direction its bearings leave
        unknown (rank 2 after one view).  The point is the filter's estimate where it determines the landmark, else where it
        linearises its bearings (:meth:`linearization_point`), else None.

        Parameters
        ----------
        sigma_angle : float, optional
            Angular noise (radians), passed to :meth:`linearization_point`.

        Returns
        -------
        dict of int to ((3,) float array or None, (3, 3) float array)
            ``{landmark: (point, Lambda_f)}`` for every tracked landmark; empty when none is tracked.
        """
        if not self.landmarks:
            return {}
        from scipy.linalg import solve_triangular

        _, determined, _ = self._joint_solve()
        d = self.d
        # The team first (its block is positive definite): A = J_LL - J_Lx J_xx^-1 J_xL over the landmarks.
        W = solve_triangular(np.linalg.cholesky(self.J[:d, :d]), self.J[:d, d:], lower=True)
        A = self.J[d:, d:] - W.T @ W
        A = 0.5 * (A + A.T)
        T = len(self.landmarks)
        # Lambda_f = (C_ff)^-1 with C = A^-1, the marginal covariance.  A landmark seen along one ray has a
        # null direction of A; the ridge PINV_RTOL * max diag(A) leaves about that much information there
        # (the flat prior's zero to 1e-10 relative) and changes the others by as little.
        ridge = PINV_RTOL * max(float(np.abs(np.diag(A)).max()), np.finfo(float).tiny)
        C = np.linalg.inv(A + ridge * np.eye(3 * T)).reshape(T, 3, T, 3)
        blocks = C[np.arange(T), :, np.arange(T), :]  # (T, 3, 3): C_ff
        info = np.linalg.inv(0.5 * (blocks + np.swapaxes(blocks, 1, 2)))
        info = 0.5 * (info + np.swapaxes(info, 1, 2))
        out: dict[int, tuple[np.ndarray | None, np.ndarray]] = {}
        for j, l in enumerate(self.landmarks):
            point = self.linearization_point(l, determined, sigma_angle)
            out[l] = (None if point is None else np.array(point, dtype=float), info[j])
        return out

    def team_information(self) -> tuple[np.ndarray, np.ndarray]:
        """Marginal information ``(H_t, b_t)`` of the team state (landmarks marginalised).

        Returns
        -------
        H_t : (3N, 3N) float array
            The team's marginal information matrix (symmetric; a pseudo-inverse Schur complement
            of the landmarks' block).
        b_t : (3N,) float array
            Its information vector, ``H_t mu_t``.
        """
        d = self.d
        if len(self.h) == d:
            return self.J.copy(), self.h.copy()
        Jxy = self.J[:d, d:]
        P = _pinv_psd(self.J[d:, d:])
        H = self.J[:d, :d] - Jxy @ P @ Jxy.T
        return 0.5 * (H + H.T), self.h[:d] - Jxy @ (P @ self.h[d:])

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mu_t (N, 3), Sigma_t (3N, 3N), H_t (3N, 3N))`` of the team.

        Returns
        -------
        mu_t : (N, 3) float array
            The team's mean positions, ``Sigma_t b_t``.
        Sigma_t : (3N, 3N) float array
            The team's marginal covariance, ``H_t^-1`` (symmetrised).
        H_t : (3N, 3N) float array
            The team's marginal information (:meth:`team_information`).
        """
        H, b = self.team_information()
        cov = np.linalg.inv(H)
        cov = 0.5 * (cov + cov.T)
        return (cov @ b).reshape(self.N, 3), cov, H
