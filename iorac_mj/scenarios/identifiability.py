"""Reports of what a run identified, in the quantities the dynamics depend on
(docs/arm4d.md A11, docs/tawe.md T17): the ``"identifiable"`` entries of metrics.json.

* Arm4D (:func:`arm4d_report`): every identifiable quantity's estimate, truth and error
  over the run, and each exact null direction with the offset the update law is
  predicted to leave along it.
* TAWE without WKI (:func:`tawe_report`): the hand's inertia I_O and first moment h_O
  about the wrist centre, the reduced-inertia error of the final estimate, the mass the
  update's conserved quantity predicts, and the damping regressor's Gram eigen-directions
  over the run with the estimate and the truth along each.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from iorac_mj.interfaces import Measurement
from iorac_mj.robots import arm4d, tawe
from iorac_mj.robots.arm4d import identifiable as arm4d_ident
from iorac_mj.robots.tawe import identifiable as tawe_ident
from iorac_mj.scenarios.metrics import Undefined

#: fractions of the run at which the identifiable errors are reported
HISTORY_FRACTIONS = (0.1, 0.25, 0.5, 0.75, 1.0)


def _history_indices(t: np.ndarray) -> list[int]:
    """Sample index at (or just before) each fraction of the run (``t`` from 0)."""
    return [int(np.searchsorted(t, f * t[-1], side="right") - 1) for f in HISTORY_FRACTIONS]


# ----------------------------------------------------------------------------- Arm4D
def arm4d_report(
    t: np.ndarray,
    p_hat: np.ndarray,
    case: str,
    theta0: np.ndarray,
    gamma_inv: np.ndarray,
    uncertain_body: str = "study",
) -> dict[str, Any]:
    """The ``"identifiable"`` entry of an Arm4D run (``uncertain_body``: the controller's
    body model, ``"study"`` or ``"consistent"``).

    Args:
        t: (N,) sample times [s]; p_hat: (N, n_θ) the estimates; case: ``link4``/``link34``;
        theta0: (n_θ,) the initial estimate; gamma_inv: (n_θ,) the update gains γ⁻¹.

    ``quantities``: name → estimate, true, error and relative error at the end, and the
    error at :data:`HISTORY_FRACTIONS` of the run (``error_history``, with its times).
    ``null_directions``: name → coefficients, the predicted final offset α (θ̂ → θ* + α n)
    and the offset each named entry is predicted to carry, the entries' final errors, and
    the drift of the conserved nᵀΓθ̂ over the run (0 for the exact law, docs/arm4d.md A11).
    ``predicted_com_error_norm``: :func:`arm4d_predicted_com_errors`.
    """
    theta_true = arm4d.theta_star(case, uncertain_body)
    names, A = arm4d_ident.identifiable_matrix(case, uncertain_body)
    true = A @ theta_true
    idx = _history_indices(t)
    hist = p_hat[idx] @ A.T - true  # (n_hist, k)
    final = A @ p_hat[-1]
    quantities = {}
    for i, name in enumerate(names):
        err = float(final[i] - true[i])
        quantities[name] = {
            "estimate": float(final[i]),
            "true": float(true[i]),
            "error": err,
            "relative_error": err / abs(true[i]) if true[i] != 0 else Undefined("the true value is 0"),
            "error_history": hist[:, i].tolist(),
        }
    pnames = list(arm4d.parameter_names(case, uncertain_body))
    nulls = {}
    gamma = 1.0 / np.asarray(gamma_inv, float)
    directions = arm4d_ident.null_directions(case, uncertain_body)
    alphas = arm4d_ident.predicted_null_offsets(list(directions.values()), theta0, theta_true, gamma_inv)
    # the predicted error of every entry: all directions together (they may share entries)
    predicted = sum((a * n for a, n in zip(alphas, directions.values(), strict=True)), np.zeros(len(pnames)))
    for (name, n), alpha in zip(directions.items(), alphas, strict=True):
        support = np.flatnonzero(n)
        w = gamma * n
        nulls[name] = {
            "coefficients": {pnames[j]: float(n[j]) for j in support},
            "predicted_offset": float(alpha),
            "predicted_entry_errors": {pnames[j]: float(predicted[j]) for j in support},
            "final_entry_errors": {pnames[j]: float(p_hat[-1, j] - theta_true[j]) for j in support},
            "conserved_drift": float(abs(w @ (p_hat[-1] - theta0))),
            "conserved_scale": float(np.abs(w * (p_hat[-1] - theta0)).max()),
        }
    return {
        "history_times_s": [float(t[i]) for i in idx],
        "quantities": quantities,
        "null_directions": nulls,
        "predicted_com_error_norm": arm4d_predicted_com_errors(case, theta0, gamma_inv, uncertain_body),
    }


def arm4d_predicted_com_errors(
    case: str, theta0: np.ndarray, gamma_inv: np.ndarray, uncertain_body: str = "study"
) -> dict[str, float]:
    """|d̂ − d| [m] per uncertain body when every identifiable quantity has converged and
    the null directions carry their predicted offsets (``link34``: the first-moment x
    split, or for consistent bodies the mass and first moment moved along joint 4;
    ``link4``: 0)."""
    star = arm4d.theta_star(case, uncertain_body)
    theta = star
    directions = list(arm4d_ident.null_directions(case, uncertain_body).values())
    for alpha, n in zip(
        arm4d_ident.predicted_null_offsets(directions, theta0, star, gamma_inv), directions, strict=True
    ):
        theta = theta + alpha * n
    coms = arm4d.estimated_com(theta, case, uncertain_body)
    return {f"link{k}": float(np.linalg.norm(v - arm4d.true_com_of_difference(k))) for k, v in coms.items()}


# ------------------------------------------------------------------------------ TAWE
def tawe_damping_gram(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    *,
    every: int = 25,
    model: tawe.TaweIORACModel | None = None,
) -> np.ndarray:
    """(9, 9) time-averaged Gram (1/T) ∫ Y₂ Y₂ᵀ dt [rad²/s²] of the damping regressor
    Y₂ = diag(q̇) J_c (docs/tawe.md T9) along a recorded no-WKI run (q, q̇: (N, 9) study
    coordinates), J_c from the controller model at every ``every``-th sample (the
    reference is below 0.4 Hz: 50 ms is fine)."""
    model = model or tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe.load())
    gram = np.zeros((9, 9))
    picks = range(0, len(t), every)
    for k in picks:
        model.observe(Measurement(float(t[k]), q[k], qd[k]))
        y = qd[k][:, None] * model.Jc_study
        gram += y @ y.T
    return gram / len(picks)


def tawe_reduced_damping(b: np.ndarray, model: tawe.TaweIORACModel | None = None) -> np.ndarray:
    """(D̄₁₁, D̄₁₂, D̄₂₂) [N·m·s/rad] of D̄ = J_cᵀ diag(b) J_c at the closed pose with
    q_RUD = q_FE = 0: the reduced damping the compensator J_cᵀ(b ∘ q̇) applies (``b`` the 9
    study-coordinate coefficients)."""
    model = model or tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe.load())
    data = mujoco.MjData(model.model)
    tawe.closed_chain(model.model).place(data, np.zeros(2), np.zeros(2))
    q, qd = tawe.study_state(model.model, data)
    model.observe(Measurement(0.0, q, qd))
    J = model.Jc_study
    D = J.T @ (np.asarray(b, float)[:, None] * J)
    return np.array([D[0, 0], D[0, 1], D[1, 1]])


def tawe_report(
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    p_hat: np.ndarray,
    theta0: np.ndarray,
    gamma_inv: np.ndarray,
    study_reference: np.ndarray | None = None,
) -> dict[str, Any]:
    """The ``"identifiable"`` entry of a TAWE no-WKI run (docs/tawe.md T17): the hand about
    the wrist centre O (frame-6 axes) and the damping.

    Args:
        t, q, qd: the run's samples (study coordinates, (N, 9)); p_hat: (N, 19) estimates;
        theta0: (19,) initial estimate; gamma_inv: (19,) update gains;
        study_reference: the study's reference θ* (its reduced-inertia error is reported
            beside the estimate's, for context), optional.
    """
    params = tawe.DEFAULT_PARAMETERS
    theta = p_hat[-1]
    io_true, ho_true = tawe_ident.identifiable_hand_parameters(params)
    io_est, ho_est = tawe_ident.implied_hand_parameters(theta, params)
    v_true, v_est = tawe_ident.symmetric_to_vector(io_true), tawe_ident.symmetric_to_vector(io_est)
    # the mass is the one unidentifiable hand direction: its conserved Γ-weighted component
    # predicts where the estimate ends (Γ = diag(1/γ⁻¹), θ* any member of θ(m))
    d = tawe_ident.mass_null_direction(params)
    w = d / np.asarray(gamma_inv, float)[:10]
    exact = tawe_ident.exact_parameters(params)
    alpha = float(w @ (np.asarray(theta0, float)[:10] - exact[:10]) / (w @ d))
    hand: dict[str, Any] = {
        "frame": "ArmIMU2AdjustFrame (frame 6) axes, about the wrist centre",
        "inertia_components": list(tawe_ident.INERTIA_COMPONENTS),
        "inertia_about_wrist_centre": {
            "estimate": v_est.tolist(),
            "true": v_true.tolist(),
            "error": (v_est - v_true).tolist(),
            "relative_error_max": float(np.abs(v_est - v_true).max() / np.abs(v_true).max()),
        },
        "first_moment_about_wrist_centre": {
            "estimate": ho_est.tolist(),
            "true": ho_true.tolist(),
            "error": (ho_est - ho_true).tolist(),
            "relative_error": float(np.linalg.norm(ho_est - ho_true) / np.linalg.norm(ho_true)),
        },
        "reduced_inertia_error": tawe_ident.reduced_inertia_error(theta, params=params),
        "mass": {
            "estimate": float(theta[0]),
            "true": params.hand.mass,
            "predicted_by_conservation": params.hand.mass + alpha,
        },
    }
    if study_reference is not None:
        hand["study_reference_reduced_inertia_error"] = tawe_ident.reduced_inertia_error(
            study_reference, params=params
        )
    b_true = exact[10:]
    model = tawe.TaweIORACModel(tawe.CONTROLLER_NO_WKI, tawe.load())
    gram = tawe_damping_gram(t, q, qd, model=model)
    eig, vec = np.linalg.eigh(gram)
    order = np.argsort(eig)[::-1]
    eig, vec = eig[order], vec[:, order]
    # a fixed sign per direction (largest entry positive): the report does not flip between runs
    vec = vec * np.sign(vec[np.abs(vec).argmax(axis=0), np.arange(9)])
    damping = {
        "names": list(tawe.DAMPING_PARAMETER_NAMES),
        "gram_eigenvalues": eig.tolist(),
        "gram_eigenvalues_relative": (eig / eig[0]).tolist() if eig[0] > 0 else [0.0] * 9,
        "directions": vec.T.tolist(),
        "estimate_along": (vec.T @ theta[10:]).tolist(),
        "true_along": (vec.T @ b_true).tolist(),
        "reduced_damping_at_zero": {
            "entries": ["D11", "D12", "D22"],
            "estimate": tawe_reduced_damping(theta[10:], model).tolist(),
            "true": tawe_reduced_damping(b_true, model).tolist(),
        },
    }
    return {"hand": hand, "damping": damping}


def ratio_rows(adaptive: Sequence[float], frozen: Sequence[float]) -> list[float]:
    """Element-wise ``adaptive / frozen`` (NaN where the frozen value is 0)."""
    a, f = np.asarray(adaptive, float), np.asarray(frozen, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f != 0, a / f, np.nan).tolist()
