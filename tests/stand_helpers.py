"""Helpers shared by the procedure and operation-plugin tests (not a test module)."""


def taker(stand, rng):
    """Answer a procedure step with what the virtual stand's devices would report
    (``rng=None``: noise-free)."""
    def take(step):
        c = step.circle
        if step.kind == "sighting":
            hz, v = stand.read_sighting(step.theodolite, step.target, c, rng)
        elif step.kind == "autocollimation":
            hz, v = stand.read_autocollimation(step.theodolite, step.frame, step.face, c, rng)
        else:
            s = stand.projected_direction(step.theodolite, *step.setting, c)
            hz, v = stand.theodolite_reading(step.theodolite,
                                             stand.to_theodolite(step.theodolite, s), c, rng)
            u = stand.tracker_report(step.instrument, s, rng)
        d = dict(step.spec(), hz_deg=float(hz), v_deg=float(v))
        if step.kind == "star":
            d["vector"] = [float(x) for x in u]
        return d
    return take
