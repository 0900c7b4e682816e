"""The user's acceptance test: would a human have accepted this path? (issue 13).

A prediction the gate runs at full speed (``unc < unc_max``, Alg. 1) that fails this test is a
*false certainty*. The tests are fixed, stated once here and never tuned to a result:

* **arm** (:data:`ARM_ACCEPTANCE`, metres): the executed end point within 2 cm of the goal, the
  executed path within 3 cm RMSE of the teacher's own path to that goal, its length at most
  1.5 x the teacher's, no contact, no joint-limit violation;
* **2-D sheet** (:data:`SHEET_ACCEPTANCE`, centimetres): the end point within 0.5 cm of the goal,
  the path within 1 cm RMSE of the teacher's noise-free path, no obstacle hit (no length bound).

The simulated teachers' own correction tolerances (1.2 cm on the arm, 0.05 cm on the sheet) decide
when a teacher corrects; they are not this test.

Path RMSE: the root of the mean over time steps of the squared Euclidean distance between the
path and the teacher's path, both sampled at the same number of equally spaced phases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AcceptanceTest", "Verdicts", "ARM_ACCEPTANCE", "SHEET_ACCEPTANCE",
           "false_certainty"]


@dataclass(frozen=True)
class Verdicts:
    """What an :class:`AcceptanceTest` found, per path (all arrays of shape (K,)).

    Attributes
    ----------
    end_error, path_rmse, length_ratio : ndarray of float
    end_failed, path_failed, length_failed, unsafe : ndarray of bool
        Which criterion each path failed (``unsafe``: contact, limit violation, obstacle hit).
    """

    end_error: np.ndarray
    path_rmse: np.ndarray
    length_ratio: np.ndarray
    end_failed: np.ndarray
    path_failed: np.ndarray
    length_failed: np.ndarray
    unsafe: np.ndarray

    @property
    def failed(self) -> np.ndarray:
        """Paths that fail any criterion, shape (K,)."""
        return self.end_failed | self.path_failed | self.length_failed | self.unsafe

    @property
    def accepted(self) -> np.ndarray:
        """Paths that pass every criterion, shape (K,)."""
        return ~self.failed

    def counts(self, mask: np.ndarray | None = None) -> dict[str, int]:
        """Failures per criterion (and in all) among ``mask`` (default: every path)."""
        mask = np.ones(len(self.end_error), bool) if mask is None else np.asarray(mask, bool)
        return {"tested": int(mask.sum()), "failed": int((self.failed & mask).sum()),
                "end": int((self.end_failed & mask).sum()),
                "path": int((self.path_failed & mask).sum()),
                "length": int((self.length_failed & mask).sum()),
                "unsafe": int((self.unsafe & mask).sum())}


@dataclass(frozen=True)
class AcceptanceTest:
    """A fixed acceptance test of paths against the teacher's own paths.

    Parameters
    ----------
    end_tolerance : float
        Largest distance from the path's last point to the goal.
    path_rmse_tolerance : float
        Largest path RMSE against the teacher's path (module docstring).
    max_length_ratio : float or None
        Largest path length over the teacher's path length (None: not tested).
    unit : str
        The unit of the tolerances (reports only).
    """

    end_tolerance: float
    path_rmse_tolerance: float
    max_length_ratio: float | None
    unit: str

    def judge(self, paths, goals, teacher_paths, unsafe=None) -> Verdicts:
        """Judge ``K`` paths.

        Parameters
        ----------
        paths : array-like, shape (K, n_steps, n_dims)
            The executed (or, in a kinematic world, commanded) paths.
        goals : array-like, shape (K, n_dims)
            Where each path should end.
        teacher_paths : array-like, shape (K, n_steps, n_dims)
            The teacher's own paths to those goals, on the same phases.
        unsafe : array-like of bool, shape (K,), optional
            Paths the world reported as unsafe (contact, limit violation, obstacle hit).

        Returns
        -------
        Verdicts
        """
        paths = np.asarray(paths, dtype=float)
        teacher_paths = np.asarray(teacher_paths, dtype=float)
        if paths.ndim != 3:
            raise ValueError(f"Expected paths with shape (K, n_steps, n_dims), got {paths.shape}")
        if teacher_paths.shape != paths.shape:
            raise ValueError(f"Expected teacher_paths with shape {paths.shape}, got "
                             f"{teacher_paths.shape}")
        goals = np.asarray(goals, dtype=float)
        if goals.shape != (paths.shape[0], paths.shape[2]):
            raise ValueError(f"Expected goals with shape {(paths.shape[0], paths.shape[2])}, "
                             f"got {goals.shape}")
        K = len(paths)
        unsafe = np.zeros(K, bool) if unsafe is None else np.asarray(unsafe, dtype=bool)
        if unsafe.shape != (K,):
            raise ValueError(f"Expected unsafe with shape ({K},), got {unsafe.shape}")
        end_error = np.linalg.norm(paths[:, -1] - goals, axis=1)
        path_rmse = np.sqrt(np.mean(np.sum((paths - teacher_paths) ** 2, axis=-1), axis=-1))
        length_ratio = _lengths(paths) / np.maximum(_lengths(teacher_paths), 1e-12)
        length_failed = (np.zeros(K, bool) if self.max_length_ratio is None
                         else length_ratio > self.max_length_ratio)
        return Verdicts(end_error, path_rmse, length_ratio, end_error > self.end_tolerance,
                        path_rmse > self.path_rmse_tolerance, length_failed, unsafe.copy())

    def describe(self) -> str:
        """The test in words (reports)."""
        u = self.unit
        text = (f"end point within {self.end_tolerance:g} {u} of the goal, path within "
                f"{self.path_rmse_tolerance:g} {u} RMSE of the teacher's own path")
        if self.max_length_ratio is not None:
            text += f", length at most {self.max_length_ratio:g}x the teacher's"
        return text


def _lengths(paths: np.ndarray) -> np.ndarray:
    return np.sum(np.linalg.norm(np.diff(paths, axis=1), axis=-1), axis=1)


#: The arm's test (metres); ``unsafe`` = any contact or joint-limit violation.
ARM_ACCEPTANCE = AcceptanceTest(end_tolerance=0.02, path_rmse_tolerance=0.03,
                                max_length_ratio=1.5, unit="m")
#: The 2-D sheet's test (centimetres); ``unsafe`` = an obstacle hit.
SHEET_ACCEPTANCE = AcceptanceTest(end_tolerance=0.5, path_rmse_tolerance=1.0,
                                  max_length_ratio=None, unit="cm")


def false_certainty(verdicts: Verdicts, certain) -> dict:
    """The false-certainty rate: of the paths the gate would run at full speed (``certain``),
    the fraction that fail the test (nan when none is certain), with the counts per criterion.

    Parameters
    ----------
    verdicts : Verdicts
    certain : array-like of bool, shape (K,)
        ``unc < unc_max`` per path.
    """
    certain = np.asarray(certain, dtype=bool)
    counts = verdicts.counts(certain)
    rate = counts["failed"] / counts["tested"] if counts["tested"] else float("nan")
    return {"rate": rate, **counts}
