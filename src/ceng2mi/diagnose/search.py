"""The search: the smallest set of catalogued mistakes whose rendering reproduces a student's image.

A pixel is *explained* by a set of mistakes when the correct scene rendered with those mistakes
gives exactly the student's pixel (all three channels equal), and the correct image does not.
The score of a set is the number of pixels, over all scenes searched together, where its
rendering equals the student's image; the search maximises it with as few mistakes as it can:
greedy forward selection (each step adds the mistake that gains most), with a pair check where
no single mistake gains enough (mistakes that only show together, such as a missing ambient and
1/d on the same pixels), then backward elimination and one-for-one swaps. Searching a probe suite
at once lets the scenes tell apart mistakes that one scene alone cannot.

A finding is only named when it is worth trusting: it must explain at least MIN_PIXELS pixels
and MIN_SHARE of what was left to explain when it was added, most of the pixels it changes must
be the student's (MIN_PRECISION), and over those pixels it must be much closer to the student's
image than the image without it (MAX_ERROR_RATIO). Everything else is "unexplained".
"""

import sys
from pathlib import Path

import numpy as np

from .. import REPO
from .diagnosis import NOISE_SHARE, Diagnosis, Finding, matches as _matches  # noqa: F401

MIN_PIXELS = 5
MIN_SHARE = 0.02  # of the pixels left unexplained before the mistake was added (per scene)
MIN_PRECISION = 0.5  # of the pixels a mistake changes (with the others present), share it gets right
MAX_ERROR_RATIO = 0.5  # mean |with - student| / mean |without - student| over those pixels
PAIR_CANDIDATES = 6  # the pair check tries pairs of the best this many candidates
NATIVE_SETS = 8  # at most this many sets mixing native-only mistakes rendered whole per search
EXACT_TRIES = 3  # candidates rendered whole per step once native variants are used
def image_candidates():
    """The catalogue's mistakes that show in an image (integrator or native variants), in
    catalogue order; input-side ones are found by inputs.py."""
    from .catalogue import CATALOGUE

    return [m.id for m in CATALOGUE.values() if m.engine != "input"]


def diagnose(scene_path, student_image, *, renderer=None, tracer=None, candidates=None):
    """Diagnose one scene (see diagnose_suite)."""
    return diagnose_suite([(scene_path, student_image, renderer)], tracer=tracer,
                          candidates=candidates)[0]


def diagnose_suite(cases, *, tracer=None, candidates=None, progress=None):
    """[Diagnosis] for [(scene_path, student_image, renderer or None[, base])], searched
    together (base: the text the student's image was made from when it is not the file, see
    inputs.student_image).

    renderer: a variants.VariantRenderer of the scene (made when None); tracer: a callable
    running the student's tracer on a scene file and returning a native_runner.NativeRun, for
    the input-side checks (None skips them); candidates: mistake ids to search (default: every
    image-side mistake of the catalogue); progress: a callable taking one line (default:
    stderr when there is more than one scene)."""
    if progress is None:
        progress = _stderr_progress if len(cases) > 1 else (lambda line: None)
    candidates = list(image_candidates() if candidates is None else candidates)
    scenes = []
    bases = []
    for scene_path, student, renderer, *base in cases:
        if renderer is None:
            renderer = default_renderer(scene_path)
        scenes.append(_Scene(str(scene_path), np.asarray(student), renderer))
        bases.append(base[0] if base else None)
    progress(f"diagnose: searching {len(candidates)} mistakes over {len(scenes)} scene(s)")
    chosen = _Search(scenes, candidates, progress).run()
    diagnoses = [_diagnosis(s, chosen, candidates) for s in scenes]
    if tracer is not None:
        from .inputs import check_inputs

        for s, d, base in zip(scenes, diagnoses, bases):
            progress(f"diagnose: {s.path}: the tracer on rewritten scenes")
            d.inputs = check_inputs(s.path, tracer, s.student, base)
    for s, d in zip(scenes, diagnoses):
        if not d.note and d.unexplained > max(MIN_PIXELS, NOISE_SHARE * d.pixels):
            from .terms import fit_terms

            progress(f"diagnose: {s.path}: term-by-term fit")
            d.terms = fit_terms(s.path, s.student, explained=s.explained_mask(chosen))
    return diagnoses


def default_renderer(scene_path, threads=None):
    """A VariantRenderer that builds native variants in this source tree (its Makefile)."""
    from .variants import VariantRenderer

    return VariantRenderer(scene_path, threads=threads,
                           native_root=REPO if (REPO / "Makefile").is_file() else None)


def _stderr_progress(line):
    print(line, file=sys.stderr, flush=True)


def _integrator(mistake):
    from .catalogue import CATALOGUE

    m = CATALOGUE.get(mistake)
    return m is None or m.engine == "integrator"


def _mixed(mistakes):
    """Does the set mix a native-only mistake with others (composed unless rendered whole)?"""
    return len(mistakes) > 1 and not all(map(_integrator, mistakes))


class _Scene:
    """One scene of the search: the student's image, the renderer, match masks per set."""

    def __init__(self, path, student, renderer):
        self.path, self.student, self.renderer = path, student, renderer
        self.correct = renderer.render(frozenset())
        self.comparable = self.correct.shape == self.student.shape
        self.pixels = self.correct.shape[0] * self.correct.shape[1]
        self.differs = ~_matches(self.correct, student) if self.comparable else None
        self.differing = int(self.differs.sum()) if self.comparable else self.pixels
        self._match = {}
        self._touched = {}
        self._composed = {}
        self.exact = False  # mixed sets: composed, or rendered whole (render_exactly)
        self.native_sets = None

    def render_exactly(self, native_sets):
        """From now on render sets that mix native-only mistakes with others as a whole, as
        far as ``native_sets`` (a _NativeBudget shared by the scenes) allows."""
        self.exact, self.native_sets = True, native_sets

    def image(self, mistakes):
        """The scene rendered with ``mistakes``. A set that mixes native-only mistakes with
        others is composed from its parts (a native variant costs a tracer run per scene): the
        integrator part rendered, plus each native mistake's own change of the correct image;
        exact where the parts change different pixels, a guess where they overlap."""
        mistakes = frozenset(mistakes)
        native = sorted(m for m in mistakes if not _integrator(m))
        if len(mistakes) <= 1 or not native:
            return self._render(mistakes)
        if self.exact and self.native_sets and self.native_sets.allows(mistakes):
            from ..scene.errors import UserError

            try:
                return self._render(mistakes)
            except UserError:
                pass  # a set native/ refuses (two switches that exclude each other)
        if mistakes not in self._composed:
            image = self._render(mistakes - set(native)).astype(np.int16)
            for m in native:
                image += self._render({m}).astype(np.int16) - self.correct
            self._composed[mistakes] = np.clip(image, 0, 255).astype(np.uint8)
        return self._composed[mistakes]

    def _render(self, mistakes):
        image = self.renderer.render(frozenset(mistakes))
        if all(map(_integrator, mistakes)):
            return image
        # A native variant's changes, measured against the native correct image, applied to
        # the correct image: otherwise any native variant would "explain" the pixels where
        # the integrator and a native tracer part ways (a correct tracer on scenes/demo.txt:
        # 14 pixels, enough to name not-watertight, which changes nothing there).
        native = self._native_correct()
        if native is None or native.shape != image.shape:
            return image
        return np.where((image != native).any(axis=2)[:, :, None], image, self.correct)

    def _native_correct(self):
        if not hasattr(self, "_native"):
            self._native = None
            root = getattr(self.renderer, "native_root", None)
            if root is not None and (Path(root) / "Raytracer").is_file():
                from ..compare.native_runner import run_native

                run = run_native(Path(root) / "Raytracer", self.path)
                self._native = run.image if run.ok else None
        return self._native

    def match(self, mistakes):
        """HxW bool: where the scene rendered with ``mistakes`` is the student's image."""
        # A mistake that changes nothing on this scene alone is taken to change nothing with
        # the others either (a render, and a kernel compile, saved per set; the probe suite
        # shows each mistake on a scene of its own).
        key = self.effective(mistakes)
        cached = (key, self.exact and _mixed(key))
        if cached not in self._match:
            self._match[cached] = (_matches(self.image(key), self.student) if key
                                   else ~self.differs)
        return self._match[cached]

    def effective(self, mistakes):
        """The mistakes of the set that change this scene on their own."""
        return frozenset(m for m in mistakes if self.touched(m).any())

    def touched(self, mistake):
        """HxW bool: the pixels one mistake changes alone."""
        if mistake not in self._touched:
            self._touched[mistake] = ~_matches(self.image({mistake}), self.correct)
        return self._touched[mistake]

    def explained_mask(self, mistakes):
        return self.match(mistakes) & self.differs

    def unexplained(self, mistakes):
        return int((self.differs & ~self.match(mistakes)).sum())


class _NativeBudget:
    """How many mixed sets may still be rendered as native variants (each a run of the native
    tracer per scene)."""

    def __init__(self, count):
        self.left, self.sets = count, set()

    def allows(self, mistakes):
        if mistakes not in self.sets and self.left > 0:
            self.sets.add(mistakes)
            self.left -= 1
        return mistakes in self.sets


class _Search:
    def __init__(self, scenes, candidates, progress):
        self.scenes = [s for s in scenes if s.comparable]
        self.progress = progress
        # A mistake that changes none of the differing pixels on its own is not tried (the
        # pixels it changes, where there are any, are ones the student got right).
        self.relevant = [m for m in candidates if self._renders(m) and
                         any((s.touched(m) & s.differs).any() for s in self._differing())]

    def _renders(self, m):
        """Can the renderers render m? (A native variant may not be buildable here.)"""
        from ..scene.errors import UserError

        try:
            for s in self._differing():
                s.touched(m)
        except UserError as e:
            self.progress(f"diagnose: {m} left out: {e}")
            return False
        return True

    def _differing(self):
        return [s for s in self.scenes if s.differing]

    def score(self, mistakes):
        """Pixels, over all scenes, where the rendering with ``mistakes`` is the student's."""
        total = 0
        for s in self.scenes:
            if s.differing == 0 and not any(s.touched(m).any() for m in mistakes):
                total += s.pixels  # nothing to explain and nothing changed
            else:
                total += int(s.match(mistakes).sum())
        return total

    def significant(self, before, after):
        """Does going from set ``before`` to ``after`` explain a significant share somewhere,
        without losing more pixels than it gains overall?"""
        if self.score(after) <= self.score(before):
            return False
        total = left = 0
        for s in self._differing():
            gained = int(s.match(after).sum()) - int(s.match(before).sum())
            if gained >= max(MIN_PIXELS, MIN_SHARE * s.unexplained(before)):
                return True
            total, left = total + gained, left + s.unexplained(before)
        # A few pixels on each of several scenes (float instead of double) count together.
        return total >= max(MIN_PIXELS, MIN_SHARE * left)

    def run(self):
        if not self.relevant:
            return frozenset()
        chosen = self._grow(frozenset())
        native = [m for m in self.relevant if not _integrator(m)]
        if (len(chosen) > 1 and not all(map(_integrator, chosen))) or \
                (chosen and native and self._left_over(chosen)):
            # Composed images are a guess where a native-only mistake and another change the
            # same pixels: search on from here with real native variants (a run per set and scene).
            self.progress("diagnose: rendering sets with native-only mistakes as native variants")
            budget = _NativeBudget(NATIVE_SETS)
            for s in self.scenes:
                s.render_exactly(budget)
            chosen = self._grow(self._backward(chosen), exact=True)
        return self._trusted(chosen)

    def _grow(self, chosen, exact=False):
        while True:
            grown = self._forward(chosen, exact) or self._pair(chosen)
            if grown is None:
                return chosen
            chosen = self._backward(grown)
            if self._left_over(chosen) and not exact:  # (swaps would run many variants)
                chosen = self._swap(chosen)

    def _forward(self, chosen, exact=False):
        """The mistake that gains most, tried in order of how many still unexplained pixels it
        changes alone (an estimate of its gain: once the best gain found beats the estimate
        of the rest, they are not rendered). Where that finds nothing and pixels are left,
        every candidate is tried (a mistake that moves pixels, as a flipped image does, makes
        the others change pixels elsewhere than alone)."""
        best = self._best_addition(chosen, pruned=True)
        if best is None and self._left_over(chosen):
            # Rendering exactly, only the native-only mistakes (a few) are all tried.
            best = self._best_addition(chosen, pruned=False,
                                       only=(lambda m: not _integrator(m)) if exact else None)
        if best is None:
            return None
        self.progress(f"diagnose: + {best}")
        return chosen | {best}

    def _best_addition(self, chosen, pruned, only=None):
        if self.scenes and self.scenes[0].exact:
            return self._best_exact_addition(chosen, only)
        ranked = sorted(((self._reach(m, chosen), m) for m in self.relevant
                         if m not in chosen and (only is None or only(m))),
                        key=lambda x: -x[0])
        return self._best_of(chosen, ranked, stop=lambda reach, m, gain: pruned and (
            reach == 0 or reach <= gain))

    def _best_exact_addition(self, chosen, only):
        """Rendering native variants: the EXACT_TRIES candidates that gain most composed are
        rendered whole (a native run each), the best of them taken."""
        for s in self.scenes:
            s.exact = False
        try:
            base = self.score(chosen)
            guesses = sorted(((self.score(chosen | {m}) - base, m) for m in self.relevant
                              if m not in chosen and (only is None or only(m))),
                             key=lambda x: -x[0])
        finally:
            for s in self.scenes:
                s.exact = True
        # (every native-only candidate when only those are asked for: there are a few)
        return self._best_of(chosen, guesses[:EXACT_TRIES if only is None else len(guesses)],
                             stop=lambda guess, m, gain: guess <= 0 and not _mixed(chosen | {m}))

    def _best_of(self, chosen, ranked, stop):
        """Of ``ranked`` ((estimate, mistake) pairs, best estimate first), the mistake whose
        addition to ``chosen`` scores highest, or None where none gains significantly; the
        tries end where ``stop(estimate, mistake, best gain so far)`` says the rest can't win."""
        base = self.score(chosen)
        best, best_score = None, base
        for estimate, m in ranked:
            if stop(estimate, m, best_score - base):
                break
            sc = self.score(chosen | {m})
            if sc > best_score:
                best, best_score = m, sc
        if best is None or not self.significant(chosen, chosen | {best}):
            return None
        return best

    def _reach(self, m, chosen):
        """Pixels still unexplained with ``chosen`` that ``m`` changes on its own."""
        return sum(int((s.touched(m) & s.differs & ~s.match(chosen)).sum())
                   for s in self._differing())

    def _pair(self, chosen):
        """Two mistakes that explain the pixels together where neither does alone."""
        reach = {m: self._reach(m, chosen) for m in self.relevant if m not in chosen}
        ranked = sorted(reach, key=lambda m: -reach[m])
        top = [m for m in ranked[:PAIR_CANDIDATES] if reach[m]]
        best, best_score = None, self.score(chosen)
        for i, a in enumerate(top):
            for b in top[i + 1:]:
                sc = self.score(chosen | {a, b})
                if sc > best_score:
                    best, best_score = (a, b), sc
        if best is None:
            return None
        grown = chosen | set(best)
        # Both halves must matter: otherwise the forward step would have found the pair.
        if not (self.significant(chosen, grown) and
                all(self.significant(grown - {m}, grown) for m in best)):
            return None
        self.progress(f"diagnose: + {best[0]} and {best[1]} (together)")
        return grown

    def _left_over(self, chosen):
        """Does some scene keep enough unexplained pixels for a finding?"""
        return any(s.unexplained(chosen) >= MIN_PIXELS for s in self._differing())

    def _backward(self, chosen):
        for m in sorted(chosen):
            if len(chosen) > 1 and not self.significant(chosen - {m}, chosen):
                self.progress(f"diagnose: - {m} (the others explain as much)")
                chosen = chosen - {m}
        return chosen

    def _swap(self, chosen):
        """One mistake for another that changes the same pixels and fits better."""
        improved = True
        while improved:
            improved = False
            base = self.score(chosen)
            for m in sorted(chosen):
                rest = chosen - {m}
                for c in self.relevant:
                    if c in chosen or not self._competes(c, m):
                        continue
                    if self.score(rest | {c}) > base:
                        self.progress(f"diagnose: {m} -> {c} (fits better)")
                        chosen, improved = rest | {c}, True
                        break
                if improved:
                    break
        return chosen

    def _competes(self, c, m):
        return any((s.touched(c) & s.touched(m)).any() for s in self._differing())

    def _trusted(self, chosen):
        """Drop, one at a time, the weakest mistake that fails a trust check."""
        while chosen:
            failing = [m for m in chosen if not self._trustworthy(chosen, m)]
            if not failing:
                break
            weakest = min(failing, key=lambda m: self.score(chosen) - self.score(chosen - {m}))
            self.progress(f"diagnose: - {weakest} (not trusted: fits too few of its pixels)")
            chosen = chosen - {weakest}
        return chosen

    def _trustworthy(self, chosen, m):
        if not self.significant(chosen - {m}, chosen):
            return False
        changed = right = 0
        err_with = err_without = 0.0
        for s in self._differing():
            with_m = s.image(s.effective(chosen)).astype(np.int16)
            without = s.image(s.effective(chosen - {m})).astype(np.int16)
            student = s.student.astype(np.int16)
            where = (with_m != without).any(axis=2)
            changed += int(where.sum())
            right += int((s.match(chosen) & where).sum())
            err_with += float(np.abs(with_m - student)[where].sum())
            err_without += float(np.abs(without - student)[where].sum())
        if changed == 0 or right < MIN_PRECISION * changed:
            return False
        return err_with <= MAX_ERROR_RATIO * err_without


def _diagnosis(scene, chosen, candidates):
    d = Diagnosis(scene.path, scene.pixels, scene.differing, correct=scene.correct,
                  student=scene.student)
    if not scene.comparable:
        h, w = scene.student.shape[:2]
        d.note = (f"the image is {w} x {h}, the scene's is "
                  f"{scene.correct.shape[1]} x {scene.correct.shape[0]}")
        d.unexplained = scene.pixels
        return d
    if scene.differing == 0:
        return d
    explained = scene.explained_mask(chosen)
    for m in chosen:
        own = explained & ~scene.match(chosen - {m})
        pixels = int(own.sum())
        if pixels:  # (the search trusted it over all scenes)
            d.findings.append(Finding(m, pixels, pixels / scene.differing))
            d.variant_images[m] = scene.image({m})
            d.explained_masks[m] = own
            twins = _twins(scene, chosen, m, candidates)
            if twins:
                d.alternatives[m] = twins
    d.findings.sort(key=lambda f: (-f.pixels, f.id))
    named = frozenset(f.id for f in d.findings)
    d.unexplained = scene.differing - int(scene.explained_mask(named).sum())
    return d


def _twins(scene, chosen, m, candidates):
    """Mistakes whose renderings on this scene are identical to m's (alone): this scene
    cannot tell them apart (the probe suite can)."""
    mine = scene.image({m})
    return tuple(c for c in candidates if c != m and c not in chosen and c in scene._touched
                 and np.array_equal(scene.image({c}), mine))
