"""A diagnosis as the lines a terminal shows (ceng2mi diagnose's table, and what ceng2mi
compare prints under a failing scene)."""


def headline(d):
    return f"{d.differing} of {d.pixels} pixels differ: {d.verdict}"


def format_diagnosis(d, scene, image=None):
    """The lines of one scene's diagnosis (as compare prints it under a failing scene)."""
    if d is None:
        return [f"{scene}", f"  no diagnosis: the tracer {image}"]
    out = [f"{scene}: {headline(d)}"]
    if d.output_file is not None and d.output_file.clamp_finding:
        out.append(f"  output: {d.output_file.clamp_finding}")
    if d.note:
        out.append(f"  {d.note}")
    if d.findings:
        width = max(len("unexplained"), *(len(f.id) for f in d.findings))
        out.append(f"  {'mistake':<{width}}  {'pixels':>8}  {'share':>7}")
        for f in d.findings:
            also = d.alternatives.get(f.id)
            tail = f"  (or: {', '.join(also)}: this scene cannot tell them apart)" if also else ""
            out.append(f"  {f.id:<{width}}  {f.pixels:>8}  {100 * f.share:>6.1f}%{tail}")
        share = d.unexplained / d.differing if d.differing else 0.0
        out.append(f"  {'unexplained':<{width}}  {d.unexplained:>8}  {100 * share:>6.1f}%")
    elif d.differing and d.checkup is None:
        out.append(f"  no catalogued mistake explains them ({d.unexplained} pixels unexplained)")
    if d.checkup is not None and d.unexplained:
        placed = [f for f in d.checkup if not f.mistake]
        if placed:
            out.append(f"  the check-up's other findings may account for the "
                       f"{d.unexplained} pixels left:")
            out.extend(f"    {f.rule.title}: {f.sentence}" for f in placed)
        else:
            out.append(f"  {d.unexplained} pixels unexplained (the check-up found nothing more)")
    for f in d.inputs:
        out.append(f"  input: {f.id}: with {f.rewrite} the tracer {f.outcome}")
    for t in d.terms:
        out.append(f"  term fit: {t.text}")
    return out
