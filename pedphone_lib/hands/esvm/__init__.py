"""An ensemble of exemplar SVMs on HOG hand patches (paper section IV-B).

Every hand (right and left) of every training pedestrian becomes one *exemplar*: a
rigid HOG template learnt by a linear SVM whose positives are the exemplar patch and a
few jittered copies of it, and whose negatives are mined from windows around other
pedestrians' hands that hold a *different* object and from background windows.  Each
exemplar's raw score is mapped to a probability by its own sigmoid (Platt) fitted on
held-out hand windows, so that scores of different exemplars can be compared.  At test
time each exemplar scans a few shifted and rescaled sub-windows of the hand window,
keeps those whose overlap (IoU) with the window exceeds ``ESVM_MIN_OVERLAP`` (0.4) and
reports its best calibrated score ``p``; the object label of the best-scoring exemplar
is transferred to the hand.

Everything is batched over exemplars:

* **SVM training** -- each exemplar solves the L2-regularised squared-hinge SVM on its
  working set (P positives + a bounded cache of K hard negatives)::

      min_w,b  (lam / 2) ||[w, b / s]||^2 + sum_i C_i max(0, 1 - y_i (w.x_i + b))^2

  (``s`` = ``bias_scale``: the bias is an extra constant feature, as in liblinear).  By
  the representer theorem ``w = sum_i beta_i x_i``; with the active set A of margin
  violators fixed, the optimum solves ``(K_AA + lam / (2 C_A)) beta_A = y_A`` with
  ``K = X X^T + s^2``.  This primal Newton method (Chapelle, 2007) runs for all
  exemplars at once as batched Cholesky solves of (n x n) systems, n = P + K ~ 100,
  with a backtracking line search, until no active set changes.
* **Hard-negative mining** -- every round scores the whole negative pool with all
  templates in one matrix product; each exemplar's cache becomes its ``cache_size``
  highest-scoring admissible negatives (old support vectors stay because they still
  score high; the cache never grows beyond its bound).
* **Calibration** -- Platt's two-parameter logistic fit (with his prior-corrected
  targets) for all exemplars at once by batched Newton steps.
* **Scoring** -- HOG of all candidate sub-windows of all hands at once, times the
  (D, E) weight matrix of the selected exemplars, max over candidates, sigmoid.

Exemplar ``e`` is hand ``e % 2`` (0 right, 1 left) of training pedestrian ``e // 2``.

The package, one concept a module: :mod:`.windows` (the scanned sub-windows, background
windows), :mod:`.features` (:class:`HandFeatures`: HOG of every window), :mod:`.solver`
(the batched SVMs), :mod:`.mining` (the negative pool and the mining rounds),
:mod:`.calibration` (the Platt sigmoids), :mod:`.errors` (:class:`ESVMError`,
:class:`MuteReason`) and :mod:`.ensemble` (:class:`ExemplarSVMEnsemble`, the estimator
over them, and its file).
"""
from .calibration import platt_fit
from .ensemble import EXTRA_KEYS, FITTED_ATTRIBUTES, SETTINGS, ExemplarSVMEnsemble
from .errors import MUTE_REASONS, ESVMError, MuteReason
from .features import HandFeatures
from .windows import candidate_windows, scan_offsets

__all__ = ["platt_fit", "EXTRA_KEYS", "FITTED_ATTRIBUTES", "SETTINGS", "ExemplarSVMEnsemble", "MUTE_REASONS",
           "ESVMError", "MuteReason", "HandFeatures", "candidate_windows", "scan_offsets"]
