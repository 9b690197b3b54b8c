"""Many pedestrians in a video: tracks, the pose tracker per track, and the paper's scheduling.

Paper IV and V-A: boxes come from a pedestrian detector; with many pedestrians in view
the networks run on a subset of them in each frame while the tracker carries the rest.
:class:`MultiPedestrianTracker` does, per frame:

1. **boxes** -- every ``detect_every`` frames from the detector (or given), associated with
   the existing tracks by an optimal assignment on box overlap
   (:func:`associate`, ``scipy.optimize.linear_sum_assignment`` on IoU); in between,
   each track's box is moved at its velocity; a track the detector starts is tentative
   (neither measured nor reported) until a second detector run matches it;
2. **scheduling** -- a budget of ``budget`` pose-network runs per frame goes to the tracks
   measured least recently (:func:`schedule`; a new track is always measured); those get the pose
   network's belief maps and the gaze network, and their GPDM particle filter (eq. 13)
   is updated with the maps; every other track advances by its filter's dynamics alone
   (eq. 12) and keeps its last gaze features;
3. **hand evidence** -- the exemplar SVMs (eq. 8) run for a track every ``esvm_every``
   frames (the paper's schedule) and their term is reused in between;
4. **classification** -- the pose neighbours, gaze and prior terms and the fusion SVMs on
   every track in every frame (cheap).

With ``budget=None, esvm_every=1, use_tracker=False`` every stage runs on every pedestrian
in every frame: the single-frame pipeline, the baseline the scheduling is measured against.
"""
from __future__ import annotations

import copy
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..constants import ACTIVITIES
from ..tracking.particle_filter import GPDMParticleFilter, advance_together, blas_threads
from .detector import clip_boxes, iou_matrix


def associate(track_boxes, det_boxes, min_iou: float = 0.3, max_shift: float | None = None,
              max_scale: float = 1.5):
    """Optimal one-to-one matching of tracks to detections.

    A pair may match when its IoU is at least ``min_iou``, or, with ``max_shift`` set, when
    the detection's centre lies within ``max_shift`` track heights of the track's and the two
    heights differ by less than a factor ``max_scale`` (a box carried for several frames
    between detector runs may have drifted off the person, yet still be the nearest).
    Among the allowed pairs the assignment maximises the total IoU minus the centre shift in
    track heights (``scipy.optimize.linear_sum_assignment``).

    Returns (matches (M, 2) int array of (track row, detection row), unmatched track rows,
    unmatched detection rows).
    """
    a, b = np.asarray(track_boxes, float).reshape(-1, 4), np.asarray(det_boxes, float).reshape(-1, 4)
    nt, nd = len(a), len(b)
    if nt == 0 or nd == 0:
        return np.zeros((0, 2), int), np.arange(nt), np.arange(nd)
    m = iou_matrix(a, b)
    ok = m >= min_iou
    score = m.copy()
    if max_shift is not None:
        ca, cb = a[:, :2] + a[:, 2:] / 2, b[:, :2] + b[:, 2:] / 2
        shift = np.linalg.norm(ca[:, None] - cb[None], axis=2) / np.maximum(a[:, None, 3], 1e-6)
        ratio = b[None, :, 3] / np.maximum(a[:, None, 3], 1e-6)
        ok |= (shift <= max_shift) & (ratio < max_scale) & (ratio > 1 / max_scale)
        score = m - shift
    r, c = linear_sum_assignment(np.where(ok, -score, 1e6))
    keep = ok[r, c]
    matches = np.stack([r[keep], c[keep]], 1).astype(int)
    return matches, np.setdiff1d(np.arange(nt), matches[:, 0]), np.setdiff1d(np.arange(nd), matches[:, 1])


def schedule(last_measured: dict, budget: int | None) -> list:
    """The track ids that get the pose network this frame: the ``budget`` measured least
    recently (never measured = first; ties by id).  ``budget`` None = all."""
    order = sorted(last_measured, key=lambda k: (-np.inf if last_measured[k] is None else last_measured[k], k))
    return order if budget is None else order[:max(int(budget), 0)]


@dataclass
class Track:
    """One pedestrian followed through the video."""

    id: int
    box: np.ndarray
    first_frame: int
    filter: object = None            # GPDMParticleFilter or None
    last_measured: int | None = None
    last_esvm: int | None = None
    misses: int = 0
    hits: int = 1                          # detector runs that matched this track
    joints: np.ndarray | None = None
    joint_scores: np.ndarray = field(default_factory=lambda: np.zeros(8))
    rel_joints: np.ndarray | None = None   # box-normalised joints of the last measurement (no filter)
    gaze: np.ndarray | None = None
    hand_term: np.ndarray | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(4))
    box_frame: int = 0
    det_box: np.ndarray | None = None      # the last box a detection gave, and its frame
    det_frame: int = 0


class MultiPedestrianTracker:
    """Per-person activity along a video (see the module docstring).

    Args:
        model: a fitted :class:`~pedphone_lib.apply.model.PedestrianActivityModel`.
        detector: a callable image -> (boxes, scores) (e.g. :class:`HogPedestrianDetector`),
            or None when boxes are always given to :meth:`step`.
        budget: pose-network runs per frame (None = every track every frame).
        detect_every: run the detector every n frames (and ``confirm_gap`` frames after a
            run that started tentative tracks, so that a new pedestrian is confirmed soon).
        esvm_every: exemplar-SVM period per track in frames (paper: 50).
        use_tracker: GPDM particle filter per track (needs ``model.bank_``); False keeps the
            last measured joints, moved with the box.
        n_particles: particles per filter.
        min_iou, max_shift: association thresholds (see :func:`associate`); max_misses:
            detector runs a track may go unmatched.
        min_hits: a track started by the detector is tentative (not measured, not reported)
            until this many detector runs have matched it; a tentative track that misses one
            is dropped.  Detectors fire on background clutter now and then; a person is there
            at the next run too.  Given boxes start confirmed tracks.
        confirm_gap: frames from a run that started tentative tracks to the search that may
            confirm them: around each tentative box alone (the detector's ``detect_near``)
            when the detector has it, else a whole-frame run.
        small_every: of the whole-frame runs, every n-th searches down to the detector's
            ``min_height``; the others at the detector window's own scale (for a detector with
            ``window_height``: the upscaled search for small people costs 2-3 times as much and
            a far pedestrian is rarely new).  1 = every run.
        refresh: search around the boxes of the tracks the pose network measures, in the
            frames between whole-frame runs, so that the network sees a box on the person
            rather than one carried at a constant velocity (needs ``detect_near``); a track
            is searched for when its last detection is ``refresh_every`` frames old or more.
        detector_lag: 0 runs the whole-frame detector in the frame's own step; n > 0 runs it
            in a second thread while the frames go on, its boxes matched n frames later
            against where the tracks were in the frame it saw (a second core then does
            the dearest stage beside the rest).
        test_scales: the framings the pose network averages per measurement (factors of its
            ``pad``; None: the network's own settings, three framings for the full profile's).
            One: in a video the filter already averages over frames (see ``predict.VIDEO_SCALES``).
        blas_threads: numpy's BLAS threads during a frame (None = leave them as they are).
            The per-frame matrices are small: on one thread they cost less than handing
            them to a second one, far less when other programs share the cores.
        seed: seeds every filter (track k gets ``seed + k``).
    """

    def __init__(self, model, detector=None, budget: int | None = 3, detect_every: int = 10, esvm_every: int = 50,
                 use_tracker: bool = True, n_particles: int = 100, min_iou: float = 0.3, max_shift: float = 0.5,
                 max_misses: int = 2, min_hits: int = 2, confirm_gap: int = 2, small_every: int = 3,
                 refresh: bool = True, refresh_every: int = 4, detector_lag: int = 0, test_scales=(1.0,),
                 blas_threads: int | None = 1,
                 seed: int = 0):
        self.model = model
        self.detector = detector
        self.budget = budget
        self.detect_every = max(int(detect_every), 1)
        self.esvm_every = max(int(esvm_every), 1)
        self.use_tracker = bool(use_tracker) and bool(getattr(model, "bank_", None))
        self.n_particles = int(n_particles)
        self.min_iou = float(min_iou)
        self.max_shift = None if max_shift is None else float(max_shift)
        self.confirm_gap = max(int(confirm_gap), 1)
        self.refresh = bool(refresh)
        self.refresh_every = max(int(refresh_every), 1)
        self.detector_lag = max(int(detector_lag), 0)
        self._pool, self._pending = None, None
        self.small_every = max(int(small_every), 1)
        self._local = hasattr(detector, "detect_near")
        self.max_misses = int(max_misses)
        self.min_hits = int(min_hits)
        self.seed = int(seed)
        self.blas_threads = None if blas_threads is None else max(int(blas_threads), 1)
        self.test_scales = None if test_scales is None else tuple(float(v) for v in test_scales)
        self.tracks: dict[int, Track] = {}
        self._next_id = 0
        self._next_detect = 0
        self._last_detect = None               # the frame of the last whole-frame run in the step
        self.timings = {k: 0.0 for k in ("detector", "detector_cpu", "detector_wait", "local_search", "pose", "gaze",
                                         "tracker", "esvm_terms", "terms")}
        self.counts = {"frames": 0, "detector_runs": 0, "local_searches": 0, "pose_runs": 0, "esvm_runs": 0}
        self._pf_template = None
        if self.use_tracker:
            # the filter's per-model caches (candidate poses, variance grids) are the same
            # for every track: built once here, each track gets a shallow copy with its own state
            self._pf_template = GPDMParticleFilter(list(self.model.bank_.values()), n_particles=self.n_particles,
                                                   seed=self.seed)

    # ------------------------------------------------------------------ boxes
    def _new_track(self, box, frame: int, tid: int | None = None, confirmed: bool = False) -> Track:
        tid = self._next_id if tid is None else int(tid)
        self._next_id = max(self._next_id, tid + 1)
        pf = None
        if self._pf_template is not None:
            pf = copy.copy(self._pf_template)
            pf.seed = self.seed + tid
            pf.reset()
        tr = Track(tid, np.asarray(box, float), frame, pf, box_frame=frame,
                   hits=self.min_hits if confirmed else 1, det_box=np.asarray(box, float), det_frame=frame)
        self.tracks[tid] = tr
        return tr

    def _predict_box(self, tr: Track, frame: int) -> np.ndarray:
        # the position moves at the track's velocity; the size stays (extrapolating a
        # shrinking box would soon collapse it)
        b = tr.box.copy()
        b[:2] += (frame - tr.box_frame) * tr.velocity[:2]
        return b

    def _observe_box(self, tr: Track, frame: int, box) -> None:
        box = np.asarray(box, float)
        dt = frame - tr.det_frame
        if dt > 0:
            # a slow velocity estimate, from detection to detection: they jitter by several
            # pixels, so detections a frame or two apart move it less than ones ten apart
            gain = 0.5 * min(dt / 5.0, 1.0)
            tr.velocity = (1 - gain) * tr.velocity + gain * (box - tr.det_box) / dt
        tr.box, tr.box_frame, tr.misses = box, frame, 0
        tr.det_box, tr.det_frame = box, frame
        tr.hits += 1

    def _search_near(self, frame: int, image, trs: list) -> list:
        """The detector around each track's box; found boxes are observed.  Returns the
        tracks it found nothing for."""
        if not trs:
            return []
        t0 = time.perf_counter()
        found, _ = self.detector.detect_near(image, np.stack([tr.box for tr in trs]))
        self.timings["local_search"] += time.perf_counter() - t0
        self.counts["local_searches"] += len(trs)
        missed = []
        for tr, b in zip(trs, found):
            if np.isfinite(b).all():
                self._observe_box(tr, frame, b)
            else:
                # not where the velocity put it: slow down rather than fly off across the frame
                tr.velocity *= 0.5
                missed.append(tr)
        return missed

    def _carry(self, frame: int, W: int, H: int) -> None:
        for tr in self.tracks.values():
            tr.box, tr.box_frame = clip_boxes(self._predict_box(tr, frame), W, H)[0], frame

    def _confirm_tentative(self, frame: int, image) -> None:
        if self.detector is not None and self._local:
            due = [tr for tr in self.tracks.values()
                   if tr.hits < self.min_hits and frame - tr.first_frame >= self.confirm_gap]
            for tr in self._search_near(frame, image, due):
                del self.tracks[tr.id]

    def _detect(self, image) -> tuple[np.ndarray, float]:
        """Whole-frame detections and the CPU seconds of the thread that ran them."""
        c0 = time.thread_time()
        own = getattr(self.detector, "window_height", None)
        cheap = (own is not None and own > self.detector.min_height
                 and self.counts["detector_runs"] % self.small_every != 0)
        self.counts["detector_runs"] += 1
        boxes, _ = self.detector.detect(image, min_height=own) if cheap else self.detector(image)
        return np.asarray(boxes, float).reshape(-1, 4), time.thread_time() - c0

    def update_boxes(self, frame: int, image, boxes=None, ids=None) -> None:
        """Detections (or given ``boxes``, with optional track ``ids``) matched to the tracks."""
        H, W = image.shape[:2]
        if boxes is None and self.detector is not None and self.detector_lag > 0:
            return self._update_boxes_lagged(frame, image)
        if boxes is None and (self.detector is None or frame < self._next_detect):
            self._carry(frame, W, H)
            self._confirm_tentative(frame, image)
            return
        given = boxes is not None
        if boxes is None:
            t0 = time.perf_counter()
            boxes, cpu = self._detect(image)
            self.timings["detector"] += time.perf_counter() - t0
            self.timings["detector_cpu"] += cpu
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        if ids is not None:
            seen = set()
            for tid, b in zip(ids, boxes):
                tid = int(tid)
                seen.add(tid)
                tr = self.tracks.get(tid) or self._new_track(b, frame, tid, confirmed=True)
                self._observe_box(tr, frame, b)
            for tid in [t for t in self.tracks if t not in seen]:
                del self.tracks[tid]
            return
        tids = list(self.tracks)
        pred = np.array([self._predict_box(self.tracks[t], frame) for t in tids]).reshape(-1, 4)
        self._match(frame, frame, boxes, tids, pred, W, H, given)
        if not given:
            tentative = any(tr.hits < self.min_hits for tr in self.tracks.values())
            gap = self.confirm_gap if tentative and not self._local else self.detect_every
            self._next_detect = frame + min(gap, self.detect_every)
            self._last_detect = frame

    def _match(self, frame: int, det_frame: int, boxes, tids: list, pred, W: int, H: int, given: bool) -> None:
        """Detections of ``det_frame`` against the tracks ``tids`` whose boxes were ``pred``
        then; the tracks are carried on to ``frame``."""
        matches, lost, new = associate(pred, boxes, self.min_iou, self.max_shift)
        for ti, di in matches:
            tr = self.tracks[tids[ti]]
            if tr.det_frame <= det_frame:       # not when a search found it since
                self._observe_box(tr, det_frame, boxes[di])
                tr.box, tr.box_frame = clip_boxes(self._predict_box(tr, frame), W, H)[0], frame
            else:
                tr.hits, tr.misses = tr.hits + 1, 0
        for ti in lost:
            tr = self.tracks[tids[ti]]
            tr.misses += 1
            b = self._predict_box(tr, frame)
            tr.box, tr.box_frame = clip_boxes(b, W, H)[0], frame
            cx, cy = b[0] + b[2] / 2, b[1] + b[3] / 2
            gone = not (0 <= cx < W and 0 <= cy < H)
            if gone or tr.misses > self.max_misses or tr.hits < self.min_hits:
                del self.tracks[tids[ti]]
        for di in new:
            tr = self._new_track(boxes[di], det_frame, confirmed=given)
            tr.box, tr.box_frame = clip_boxes(tr.box, W, H)[0], frame

    def _update_boxes_lagged(self, frame: int, image) -> None:
        """The detector in a second thread: a run started at frame t is matched at frame
        t + ``detector_lag`` against the tracks' boxes of frame t (always then, waiting if it
        is not done, so that the results do not depend on the machine's speed)."""
        H, W = image.shape[:2]
        self._carry(frame, W, H)
        if self._pending is not None and frame >= self._pending[1] + self.detector_lag:
            fut, f0, tids, pred = self._pending
            self._pending = None
            t0 = time.perf_counter()
            (boxes, cpu), wall = fut.result()
            self.timings["detector_wait"] += time.perf_counter() - t0
            self.timings["detector"] += wall
            self.timings["detector_cpu"] += cpu
            keep = [k for k, t in enumerate(tids) if t in self.tracks]
            self._match(frame, f0, boxes, [tids[k] for k in keep], pred[keep].reshape(-1, 4), W, H, False)
        if self._pending is None and frame >= self._next_detect:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pedestrian-detector")
            tids = list(self.tracks)
            pred = np.array([self.tracks[t].box for t in tids]).reshape(-1, 4)
            self._pending = (self._pool.submit(self._timed_detect, np.array(image)), frame, tids, pred)
            self._next_detect = frame + self.detect_every
        self._confirm_tentative(frame, image)

    def _timed_detect(self, image):
        t0 = time.perf_counter()
        out = self._detect(image)
        return out, time.perf_counter() - t0

    def close(self) -> None:
        """Stop the detector thread (``detector_lag`` > 0), if any."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # ------------------------------------------------------------------ one frame
    def step(self, frame: int, image: np.ndarray, boxes=None, ids=None) -> list[dict]:
        """Process one RGB frame; returns one result dict per track (see :meth:`_result`)."""
        with blas_threads(self.blas_threads):
            return self._step(frame, image, boxes, ids)

    def _step(self, frame: int, image: np.ndarray, boxes, ids) -> list[dict]:
        self.update_boxes(frame, image, boxes, ids)
        self.counts["frames"] += 1
        tids = sorted(t for t, tr in self.tracks.items() if tr.hits >= self.min_hits)
        if not tids:
            return []
        trs = [self.tracks[t] for t in tids]
        measure = set(schedule({t: self.tracks[t].last_measured for t in tids}, self.budget))
        # a new track has no pose to carry yet: it is measured beyond the budget
        measure |= {t for t in tids if self.tracks[t].last_measured is None}
        mtr = [tr for tr in trs if tr.id in measure]
        if self.refresh and self._local and boxes is None and self._last_detect != frame:
            self._search_near(frame, image, [tr for tr in mtr if frame - tr.det_frame >= self.refresh_every])
        # every filter to this frame first (eq. 12), all tracks' particles in one batch per model
        t0 = time.perf_counter()
        filters = [tr.filter for tr in trs if tr.filter is not None]
        if filters:
            advance_together(filters, frame)
        self.timings["tracker"] += time.perf_counter() - t0
        # pose network + gaze network on the scheduled tracks, in one batch each
        if mtr:
            t0 = time.perf_counter()
            mb = np.stack([tr.box for tr in mtr])
            pose = self.model.pose_.predict([image], mb, test_scales=self.test_scales)
            self.counts["pose_runs"] += len(mtr)
            t1 = time.perf_counter()
            self.timings["pose"] += t1 - t0
        for k, tr in enumerate(mtr):
            t1 = time.perf_counter()
            if tr.filter is not None:
                tr.joints = tr.filter.step(frame, tr.box, pose["heatmaps"][k], pose["crop_affine"][k])
            else:
                tr.joints = pose["joints"][k]
                tr.rel_joints = (pose["joints"][k] - tr.box[:2]) / tr.box[2:]
            tr.joint_scores = pose["scores"][k]
            tr.last_measured = frame
            self.timings["tracker"] += time.perf_counter() - t1
        if mtr:
            t0 = time.perf_counter()
            g = self.model.gaze_.transform([image] * len(mtr), np.stack([tr.joints for tr in mtr]),
                                           np.stack([tr.box for tr in mtr]))
            for k, tr in enumerate(mtr):
                tr.gaze = np.asarray(g[k], float)
            self.timings["gaze"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        for tr in trs:
            if tr.id in measure:
                continue
            if tr.filter is not None:
                tr.joints = tr.filter.step(frame)
            else:
                tr.joints = tr.box[:2] + tr.rel_joints * tr.box[2:]
        self.timings["tracker"] += time.perf_counter() - t0
        # evidence terms: exemplar SVMs on the tracks due, reused hand terms for the rest
        due = [tr for tr in trs if tr.last_esvm is None or frame - tr.last_esvm >= self.esvm_every]
        rest = [tr for tr in trs if tr not in due]
        terms = {}
        clf = self.model.classifier_
        for group, key in ((due, "esvm_terms"), (rest, "terms")):
            if not group:
                continue
            t0 = time.perf_counter()
            J = np.stack([tr.joints for tr in group])
            B = np.stack([tr.box for tr in group])
            G = np.stack([tr.gaze for tr in group])
            if group is due:
                t = clf.cue_terms(J, B, G, images=[image] * len(group))
                self.counts["esvm_runs"] += len(group)
            else:
                t = clf.cue_terms(J, B, G, hand_term=np.stack([tr.hand_term for tr in group]))
            pred, proba = clf.decide(t), clf.decide_proba(t)
            for k, tr in enumerate(group):
                if group is due:
                    tr.hand_term, tr.last_esvm = t["hand"][k].copy(), frame
                terms[tr.id] = {"pred": int(pred[k]), "proba": proba[k], "gaze": t["gaze"][k], "hand": t["hand"][k],
                                "prior": t["prior"][k], "esvm": group is due}
            self.timings[key] += time.perf_counter() - t0
        return [self._result(tr, frame, terms[tr.id], tr.id in measure) for tr in trs]

    def _result(self, tr: Track, frame: int, t: dict, measured: bool) -> dict:
        """frame, track, box (4,), joints (8, 2), joint_scores (8,) of the track's last pose
        measurement, pred, proba (3,), gaze/hand/prior terms (3,), measured, esvm flags."""
        return {"frame": frame, "track": tr.id, "box": tr.box.copy(), "joints": np.asarray(tr.joints, float).copy(),
                "joint_scores": np.asarray(tr.joint_scores, float).copy(), "pred": t["pred"],
                "proba": np.asarray(t["proba"], float), "gaze": t["gaze"], "hand": t["hand"], "prior": t["prior"],
                "measured": bool(measured), "esvm": bool(t["esvm"])}


def result_records(results: list[dict], model) -> list[dict]:
    """JSON-ready records of :meth:`MultiPedestrianTracker.step` results."""
    out = []
    for r in results:
        rec = model.records({"joints": r["joints"][None], "joint_scores": r["joint_scores"][None],
                             "pred": np.array([r["pred"]]), "proba": r["proba"][None], "gaze": r["gaze"][None],
                             "hand": r["hand"][None], "prior": r["prior"][None]}, r["box"])[0]
        out.append({"frame": int(r["frame"]), "track": int(r["track"]), **rec,
                    "pose_measured": r["measured"], "esvm_ran": r["esvm"]})
    return out


def match_to_truth(records: list[dict], truth, min_iou: float = 0.5) -> dict:
    """Predicted person records of a video (dicts with ``frame``, ``track``, ``box``,
    ``activity``) matched to the ground-truth rows of a scene (a ``PedestrianSet``), frame
    by frame, one to one by IoU (>= ``min_iou``).

    Returns (arrays over truth rows): ``track`` (N,) matched track id or -1, ``pred`` (N,)
    predicted class or -1, ``iou`` (N,); and ``n_unmatched_predictions``.
    """
    n = len(truth)
    track, pred, iou = np.full(n, -1), np.full(n, -1), np.zeros(n)
    by_frame: dict[int, list] = {}
    for r in records:
        by_frame.setdefault(int(r["frame"]), []).append(r)
    spare = 0
    for f in np.unique(truth.frame):
        rows = np.flatnonzero(truth.frame == f)
        recs = by_frame.get(int(f), [])
        if not recs:
            continue
        m, _, extra = associate(truth.boxes[rows], np.array([r["box"] for r in recs], float), min_iou)
        spare += len(extra)
        for ti, di in m:
            track[rows[ti]] = int(recs[di]["track"])
            pred[rows[ti]] = ACTIVITIES.index(recs[di]["activity"])
            iou[rows[ti]] = iou_matrix(truth.boxes[rows[ti]], np.asarray(recs[di]["box"], float))[0, 0]
    spare += sum(len(v) for f, v in by_frame.items() if f not in set(truth.frame.tolist()))
    return {"track": track, "pred": pred, "iou": iou, "n_unmatched_predictions": int(spare)}


__all__ = ["associate", "schedule", "Track", "MultiPedestrianTracker", "result_records", "match_to_truth"]
