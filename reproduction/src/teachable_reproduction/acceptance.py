"""The thesis experiments' fixed acceptance tests: would a human have accepted this path?

A prediction the gate runs at full speed (``unc < unc_max``, Alg. 1) that fails its test is a
*false certainty*. The tests are fixed, stated once here and never tuned to a result:

* **arm** (:data:`ARM_ACCEPTANCE`, metres): the executed end point within 2 cm of the goal, the
  executed path within 3 cm RMSE of the teacher's own path to that goal, its length at most
  1.5 x the teacher's, no contact, no joint-limit violation;
* **2-D sheet** (:data:`SHEET_ACCEPTANCE`, centimetres): the end point within 0.5 cm of the goal,
  the path within 1 cm RMSE of the teacher's noise-free path, no obstacle hit (no length bound).

The simulated teachers' own correction tolerances (1.2 cm on the arm, 0.05 cm on the sheet) decide
when a teacher corrects; they are not these tests. :class:`teachable.teaching.AcceptanceTest`
defines what a test checks.
"""

from __future__ import annotations

from teachable.teaching import AcceptanceTest

__all__ = ["ARM_ACCEPTANCE", "SHEET_ACCEPTANCE"]

#: The arm's test (metres); ``unsafe`` = any contact or joint-limit violation.
ARM_ACCEPTANCE = AcceptanceTest(end_tolerance=0.02, path_rmse_tolerance=0.03,
                                max_length_ratio=1.5, unit="m")
#: The 2-D sheet's test (centimetres); ``unsafe`` = an obstacle hit.
SHEET_ACCEPTANCE = AcceptanceTest(end_tolerance=0.5, path_rmse_tolerance=1.0,
                                  max_length_ratio=None, unit="cm")
