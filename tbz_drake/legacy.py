"""Scenarios of the old flat form (before the typed choices), read only to say how to write
them now.

An old scenario named its choices with strings and kept every option flat: ``mode: tbs``,
``controller: ibvs``, ``refine: none``, ``noise_px: 0.5``, ``q0: [...]``. Later forms kept five
choices inside the typed ones as strings (:data:`STRING_CHOICES`: ``!Planar {normal_policy:
first}``, ``!Ibvs {interaction: current, depths: layout}``, ``!ImageRefine {interaction: ...}``,
``!Qp {solver: osqp}`` and a fault's ``kind: hidden``). Loading either raises a one-line error
that gives the new spelling of the first old key; :func:`upgrade` turns a whole old scenario into
the new form (``tbz-drake upgrade FILE`` prints it).
"""

from tbz_drake.schema import Tagged, flow

#: Old keys that moved, and the new field each moved into.
MOVED = {
    "mode": "teacher", "q_teach": "teacher", "A_f": "teacher", "A_star": "teacher",
    "X_WF": "teacher", "zoom_start": "teacher", "zoom_end": "teacher",
    "features": "camera", "render_supersample": "camera", "render_backend": "camera",
    "noise_px": "camera", "quantize": "camera", "seed": "camera", "feature_faults": "camera",
    "rotation_estimate": "controller", "X_WV": "controller", "gains": "controller",
    "refine": "controller", "refinement": "controller", "depth_estimate": "controller",
    "depth_adaptation": "controller", "ibvs_interaction": "controller",
    "ibvs_depths": "controller", "baseline_gain": "controller",
    "q0": "arm", "time_step": "arm", "control_rate_hz": "arm",
    "markers_T": "target",
}
#: For an old key that only mattered beside another, that other key's value, so that the new
#: spelling of the key alone says where it goes.
NEEDS = {"q_teach": {"mode": "tbs"}, "features": {"camera": "rendered"},
         "render_supersample": {"camera": "rendered"}, "render_backend": {"camera": "rendered"},
         "X_WV": {"rotation_estimate": "vanishing_points"},
         "depth_adaptation": {"depth_estimate": "adaptive"},
         "ibvs_interaction": {"controller": "ibvs"}, "ibvs_depths": {"controller": "ibvs"},
         "baseline_gain": {"controller": "ibvs"}}
#: Fields that kept their name but took a type in place of a string.
RETYPED = ("camera", "controller", "target")

_DISCS = [[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0], [-0.05, 0.05, 0.0]]


#: The choices that were strings inside a typed config, and their types now: ``{tag: {field:
#: {old string: new tag}}}``.
STRING_CHOICES = {
    "Ibvs": {"interaction": {"mean": "AtMean", "current": "AtCurrent", "desired": "AtDesired"},
             "depths": {"homography": "HomographyDepths", "layout": "LayoutDepths"}},
    "ImageRefine": {"interaction": {"mean": "AtMean", "current": "AtCurrent",
                                    "desired": "AtDesired"}},
    "Planar": {"normal_policy": {"prior": "PriorNormal", "first": "FirstNormal",
                                 "reestimate": "ReestimatedNormal"}},
    "Qp": {"solver": {"clarabel": "Clarabel", "osqp": "Osqp"}},
}
#: A fault's ``kind`` strings and their types.
FAULT_KINDS = {"hidden": "Hidden", "collinear": "Collinear"}


def old_keys(data):
    """The top-level keys of ``data`` that belong to an old form, in order: the flat form's,
    and those whose value holds a string choice (:func:`string_choices`)."""
    return [key for key, value in data.items()
            if key in MOVED or (key in RETYPED and isinstance(value, str))
            or string_choices(value, key)]


def string_choices(node, path=""):
    """``[(path, old value, {old string: new tag})]`` of the string choices of the earlier
    typed form under ``node`` (data with tags as :class:`~tbz_drake.schema.Tagged`);
    ``reestimate_threshold`` comes with no choices (None)."""
    found = []
    if isinstance(node, Tagged):
        body = node.value if isinstance(node.value, dict) else {}
        for name, names in STRING_CHOICES.get(node.tag, {}).items():
            if isinstance(body.get(name), str):
                found.append((f"{path}.{name}", body[name], names))
        if node.tag == "Planar" and "reestimate_threshold" in body:
            found.append((f"{path}.reestimate_threshold", body["reestimate_threshold"], None))
        if node.tag == "Ideal":
            for k, fault in enumerate(body.get("faults") or []):
                if isinstance(fault, dict) and isinstance(fault.get("kind"), str):
                    found.append((f"{path}.faults[{k}].kind", fault["kind"], FAULT_KINDS))
        for name, value in body.items():
            found += string_choices(value, f"{path}.{name}")
    elif isinstance(node, dict):
        for name, value in node.items():
            found += string_choices(value, f"{path}.{name}" if path else str(name))
    return found


def retype(node, unused=None, path=""):
    """``node`` with every string choice of the earlier typed form (:func:`string_choices`)
    turned into its type; a value that names no type is kept as it is (loading it then says
    what is allowed), and ``reestimate_threshold`` beside another policy than ``reestimate``
    goes into ``unused`` (``{path: why}``)."""
    unused = {} if unused is None else unused
    if isinstance(node, dict):
        return {k: retype(v, unused, f"{path}.{k}" if path else str(k)) for k, v in node.items()}
    if isinstance(node, list):
        return [retype(v, unused, f"{path}[{k}]") for k, v in enumerate(node)]
    if not isinstance(node, Tagged) or not isinstance(node.value, dict):
        return node
    body = dict(node.value)
    for name, names in STRING_CHOICES.get(node.tag, {}).items():
        old = body.get(name)
        if isinstance(old, str) and old in names:
            del body[name]
            body["normal" if name == "normal_policy" else name] = Tagged(names[old], {})
    if node.tag == "Planar" and "reestimate_threshold" in body:
        threshold = body.pop("reestimate_threshold")
        normal = body.get("normal")
        if isinstance(normal, Tagged) and normal.tag == "ReestimatedNormal":
            normal.value = {**(normal.value or {}), "threshold": threshold}
        else:
            unused[f"{path}.reestimate_threshold"] = (
                f"it was {flow(threshold)}, and only the reestimate policy "
                "(!ReestimatedNormal {threshold}) has a threshold")
    if node.tag == "Ideal" and isinstance(body.get("faults"), list):
        body["faults"] = [
            {**f, "kind": Tagged(FAULT_KINDS[f["kind"]], {})}
            if isinstance(f, dict) and isinstance(f.get("kind"), str) and f["kind"] in FAULT_KINDS
            else f
            for f in body["faults"]]
    return Tagged(node.tag, {k: retype(v, unused, f"{path}.{k}") for k, v in body.items()})


def refuse_old_form(data, source):
    """Raise ``ValueError`` with one line giving the new spelling when ``data`` (a scenario's
    YAML data) uses the old flat form."""
    keys = old_keys(data)
    if not keys:
        return
    key = keys[0]
    choices = [] if key in MOVED else string_choices(data[key], key)
    if choices:
        where, old, names = choices[0]
        if names is not None and old not in names:
            tags = [f"!{tag} {{}}" for tag in names.values()]
            raise ValueError(f"{source}: {where}: must be {', '.join(tags[:-1])} or {tags[-1]}, "
                             f"got {old!r}")
        new = retype(data[key], path=key)
        raise ValueError(f"{source}: {where}: {flow(old)}: a string choice of an earlier form; "
                         f"write {key}: {flow(new)} (tbz-drake upgrade FILE prints a whole file "
                         "in the new form)")
    home = MOVED.get(key, key)
    new = upgrade(data)
    if home not in new:  # the key did nothing here: say where it goes when it matters
        new = upgrade({**data, **NEEDS.get(key, {})})
    spelling = f"{home}: {flow(new[home])}" if home in new else f"{home}: (leave it out)"
    raise ValueError(f"{source}: {key}: the old flat form; write {spelling} (tbz-drake upgrade "
                     "FILE prints a whole file in the new form)")


#: Why an old key has no place in the new form, when the old form ignored it for the choices
#: made: the choice it needs.
UNUSED = {
    "q_teach": "only teach by showing (mode: tbs) has a teach pose",
    **{key: "teach by showing (mode: tbs) has no fixed camera to zoom"
       for key in ("A_f", "A_star", "X_WF", "zoom_start", "zoom_end")},
    **{key: "only a rendered camera (camera: rendered) has it; the ideal camera projects "
            "exactly" for key in ("features", "render_supersample", "render_backend")},
    **{key: "a rendered camera (camera: rendered) has no pixel noise, quantisation or injected "
            "faults: its renders and their extraction are what it sees"
       for key in ("noise_px", "quantize", "seed", "feature_faults")},
    **{key: "only the TBZ controller (controller: tbz) has it"
       for key in ("gains", "rotation_estimate", "refine", "refinement", "depth_estimate")},
    "X_WV": "only the vanishing-point rotation (rotation_estimate: vanishing_points) has a rig",
    "depth_adaptation": "only the adaptive depth (depth_estimate: adaptive) has these settings",
    "ibvs_interaction": "only IBVS (controller: ibvs) has it",
    "ibvs_depths": "only IBVS (controller: ibvs) has it",
    "baseline_gain": "only a baseline (controller: ibvs, pbvs or hbvs) has it; the TBZ "
                     "controller's gains are under gains",
}


def _pick(data, names, rename=None, used=None):
    rename = rename or {}
    if used is not None:
        used.update(k for k in names if k in data)
    return {rename.get(k, k): data[k] for k in names if k in data}


def upgrade(data):
    """The new form of an old flat scenario's data (tags as :class:`~tbz_drake.schema.Tagged`);
    see :func:`upgrade_report`."""
    return upgrade_report(data)[0]


def upgrade_report(data):
    """``(new, unused)``: the new form of an old flat scenario's data (tags as
    :class:`~tbz_drake.schema.Tagged`), and ``{old key: why it has no place there}`` for every
    old key the old form ignored for the choices made (``q_teach`` in teach by zooming, the
    TBZ gains under a baseline, a rendered camera's ``noise_px``, ...). Every other key is
    translated; keys already in the new form pass through."""
    if not old_keys(data):
        return dict(data), {}
    if not any(key in MOVED or (key in RETYPED and isinstance(value, str))
               for key, value in data.items()):
        unused = {}
        return retype(dict(data), unused), unused
    old = dict(data)
    out = {}
    used = {"mode", "camera", "controller", "target"} & set(old)
    # Who teaches.
    mode = old.get("mode", "tbz")
    if mode == "tbs":
        out["teacher"] = Tagged("Showing", _pick(old, ("q_teach",), used=used))
    else:
        zoom = _pick(old, ("A_f", "A_star", "X_WF", "zoom_start", "zoom_end"), used=used)
        if zoom or "mode" in old:
            out["teacher"] = Tagged("Zooming", zoom)
    # The camera model.
    rendered = old.get("camera") == "rendered"
    if rendered:
        body = _pick(old, ("render_supersample", "render_backend"),
                     {"render_supersample": "supersample", "render_backend": "backend"}, used)
        if "features" in old:
            used.add("features")
            if old["features"] == "klt":
                body = {"extractor": Tagged("Klt", {}), **body}
        out["camera"] = Tagged("Rendered", body)
    else:
        body = _pick(old, ("noise_px", "quantize", "seed", "feature_faults"),
                     {"feature_faults": "faults"}, used)
        if body or "camera" in old:
            out["camera"] = Tagged("Ideal", body)
    # The controller.
    kind = old.get("controller", "tbz")
    if kind == "tbz":
        body = _pick(old, ("gains",), used=used)
        used.update({"rotation_estimate", "refine", "depth_estimate"} & set(old))
        if old.get("rotation_estimate") == "vanishing_points":
            body["rotation"] = Tagged("VanishingPoints", _pick(old, ("X_WV",), used=used))
        if old.get("refine") == "none":
            body["refine"] = Tagged("NoRefine", {})
        elif "refinement" in old:
            used.add("refinement")
            body["refine"] = Tagged("ImageRefine", old["refinement"] or {})
        if old.get("depth_estimate") == "adaptive":
            used.add("depth_adaptation")
            body["depth"] = Tagged("AdaptiveDepth", old.get("depth_adaptation") or {})
        if body or any(k in old for k in ("controller", "refine", "depth_estimate",
                                          "rotation_estimate")):
            out["controller"] = Tagged("Tbz", body)
    else:
        body = _pick(old, ("baseline_gain",), {"baseline_gain": "gain"}, used)
        if kind == "ibvs":
            body.update(_pick(old, ("ibvs_interaction", "ibvs_depths"),
                              {"ibvs_interaction": "interaction", "ibvs_depths": "depths"},
                              used))
        out["controller"] = Tagged(str(kind).capitalize(), body)
    # The arm.
    arm = _pick(old, ("q0", "time_step", "control_rate_hz"), used=used)
    if arm:
        out["arm"] = Tagged("Simulated", arm)
    # The target.
    target = old.get("target", "discs")
    markers = old.get("markers_T")
    used.add("markers_T")
    if target == "grid":
        out["target"] = Tagged("Grid", {})
    elif markers is not None and [[float(x) for x in m] for m in markers] != _DISCS:
        out["target"] = Tagged("Points", {"markers_T": markers})
    elif "target" in old:
        out["target"] = Tagged("Discs", {})
    for key, value in old.items():
        if key not in MOVED and key not in RETYPED:
            out[key] = value
    unused = {key: UNUSED.get(key, "the old form ignored it here") for key in old
              if key in MOVED and key not in used}
    return retype(out, unused), unused
