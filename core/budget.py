"""Declarative error budgets (Tables 3-6 of the paper).

A :class:`Budget` is a linked tree of :class:`Result` s. Each result has :class:`Component` s,
each with a printed sigma (a direction/roll pair, or one value for all axes; arcsec), a count
``n`` and optionally a link (``ref``) to the result that produces it, or a leaf ``model`` rule
computing it from the budget's parameters. Totals follow the paper::

    sigma_total = sqrt(sum_i n_i sigma_i^2)          (direction and roll separately)

and the paper's helper rules (``rule`` of a result): ``internal_frame``
(``sigma_XY = sqrt(sigma_star^2 + sigma_theod^2)/sqrt(n)``, ``sigma_Z ~ sigma_XY * 2/phi``) and
``star_tracker`` (``sigma_xy ~ Delta/40``, ``sigma_z ~ sigma_xy * 2/phi``). Leaf rules:
``fraction`` (``Delta / k``) and ``tolerance`` (a maximum linear deviation over a length, as an
angle, divided by ``tolerance_k``).

Every result is evaluated two ways:

* **printed** - from the table's *own printed* components (what the paper's figure should follow
  from; links are not followed; a component printed in micrometres uses its leaf rule). This is
  compared with the printed figure and flagged where the figure is not the computed one rounded
  up at the printed precision.
* **model** - through the links, from the leaves and the parameters, with what-if overrides
  (:func:`apply_overrides`). Changing the theodolite, the number of points, the field of view...
  changes every dependent total.

Values here are in **arcseconds** (the budget is an edge artefact, like the paper's tables);
:func:`roll_check` works in radians inside and reports arcsec.

A second part checks the paper's roll rule against the exact least-squares information matrix
of vector observations (:func:`vector_lsq_sigmas`, :func:`roll_check`). Monte Carlo runs are
simulations (:mod:`staralign.sim.budget_mc`); the virtual-stand Monte Carlo of a budget's own
parameters is :func:`staralign.sim.montecarlo.budget_study` (``staralign budget --monte-carlo
N``).
"""
from __future__ import annotations

import copy
import json
import math
import pathlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import Decimal

import numpy as np
from staralign.core.rotations import ARCSEC, DEG

RESULT_RULES = ("sum", "internal_frame", "star_tracker")
LEAF_RULES = ("fraction", "tolerance")


class BudgetError(ValueError):
    """A budget document or a what-if is invalid; the message names the result / component."""


# --------------------------------------------------------------------------- values

@dataclass(frozen=True)
class Sigma:
    """1-sigma in arcsec: ``xy`` = boresight direction (per axis X, Y), ``z`` = roll about it."""

    xy: float
    z: float

    @classmethod
    def one(cls, v: float) -> Sigma:
        return cls(float(v), float(v))

    @property
    def single(self) -> bool:
        return self.xy == self.z

    def scaled(self, k: float) -> Sigma:
        return Sigma(self.xy * k, self.z * k)

    def text(self, decimals: int = 2) -> str:
        if self.single:
            return f"{self.xy:.{decimals}f}\""
        return f"{self.xy:.{decimals}f}\"/{self.z:.{decimals}f}\""

    def as_list(self) -> list[float]:
        return [self.xy, self.z]


def combine(terms: Iterable[tuple[float, Sigma | None]]) -> Sigma | None:
    """``sqrt(sum n_i sigma_i^2)`` per part; ``None`` when every term is ``None`` (a dash)."""
    sxy = sz = 0.0
    seen = False
    for n, s in terms:
        if s is None:
            continue
        seen = True
        sxy += n * s.xy ** 2
        sz += n * s.z ** 2
    return Sigma(math.sqrt(sxy), math.sqrt(sz)) if seen else None


def theodolite_single(circle: float = 2.0, pointing: float = 1.0, wobble: float = 2.0) -> float:
    """Table 6: one theodolite measurement from circle reading, autocollimation pointing and
    vertical-axis wobble (arcsec): ``sqrt(2^2 + 1^2 + 2^2) = 3``."""
    return math.sqrt(circle ** 2 + pointing ** 2 + wobble ** 2)


def internal_frame_sigma(sigma_star: float, sigma_theod: float, n: float,
                         fov_rad: float) -> Sigma:
    """Table 5 (**): ``sigma_XY = sqrt(s_star^2 + s_theod^2)/sqrt(n)``,
    ``sigma_Z ~ sigma_XY*2/phi`` (arcsec in, arcsec out; ``fov_rad`` in radians)."""
    if n <= 0:
        raise BudgetError(f"internal frame: number of points must be positive, got {n}")
    if fov_rad <= 0:
        raise BudgetError(f"internal frame: field of view must be positive, got {fov_rad}")
    xy = math.sqrt(sigma_star ** 2 + sigma_theod ** 2) / math.sqrt(n)
    return Sigma(xy, xy * 2.0 / fov_rad)


def star_tracker_sigma(resolution: float, fov_rad: float, fraction: float = 40.0) -> Sigma:
    """Table 3 footnote: ``sigma_xy ~ Delta/40``, ``sigma_z ~ sigma_xy * 2/phi``."""
    if fov_rad <= 0:
        raise BudgetError(f"star tracker: field of view must be positive, got {fov_rad}")
    xy = resolution / fraction
    return Sigma(xy, xy * 2.0 / fov_rad)


def rounded_up(value: float, decimals: int) -> float:
    """``value`` rounded up at ``decimals`` places (a float-noise tolerance of 1e-9)."""
    k = 10 ** decimals
    return math.ceil(value * k - 1e-9) / k


def _decimals(x: float) -> int:
    exp = Decimal(repr(float(x))).normalize().as_tuple().exponent
    return max(0, -int(exp))


# --------------------------------------------------------------------------- model

@dataclass
class Component:
    id: str
    name: str
    n: float = 1.0
    sigma: dict[str, Sigma | None] = field(default_factory=dict)  #: printed, per variant
    ref: str | None = None  #: id of the result that produces this component
    model: dict | None = None  #: leaf rule {"rule": "fraction"|"tolerance", ...}
    n_model: tuple[str, ...] | None = None  #: params whose product is n in the model
    text: str | None = None  #: printed text when not in arcsec ("max 5 um")
    override: Sigma | None = None  #: what-if: fixed sigma in the model
    n_override: float | None = None  #: what-if: count in the model


@dataclass
class Result:
    id: str
    table: int
    item: str
    rule: str = "sum"
    printed: dict[str, Sigma | None] = field(default_factory=dict)
    components: list[Component] = field(default_factory=list)
    note: str | None = None
    model_repeats: str | None = None  #: param: the model total is divided by sqrt(it)
    override: Sigma | None = None  #: what-if: fixed total in the model

    def component(self, cid: str) -> Component:
        for c in self.components:
            if c.id == cid:
                return c
        raise BudgetError(f"result {self.id!r} has no component {cid!r} "
                          f"(has: {', '.join(c.id for c in self.components) or 'none'})")


@dataclass
class Budget:
    variants: list[str]
    params: dict[str, dict[str, float]]  #: name -> variant -> value
    results: dict[str, Result]
    title: str = ""
    source: str = ""
    param_docs: dict[str, str] = field(default_factory=dict)
    variant_notes: dict[str, str] = field(default_factory=dict)
    applied: list[str] = field(default_factory=list)  #: what-ifs applied, as typed

    def result(self, rid: str) -> Result:
        try:
            return self.results[rid]
        except KeyError:
            raise BudgetError(f"no result {rid!r} in the budget (has: "
                              f"{', '.join(self.results)})") from None

    def param(self, name: str, variant: str) -> float:
        try:
            return self.params[name][variant]
        except KeyError:
            raise BudgetError(f"parameter {name!r} is not defined for variant {variant!r}") \
                from None


# --------------------------------------------------------------------------- loading

def _sigma_value(v, where: str) -> Sigma | None:
    if v is None:
        return None
    if isinstance(v, bool):
        raise BudgetError(f"{where}: sigma must be a number or [direction, roll], got {v!r}")
    if isinstance(v, (int, float)):
        if not math.isfinite(v) or v < 0:
            raise BudgetError(f"{where}: sigma must be a finite non-negative number, got {v!r}")
        return Sigma.one(v)
    if isinstance(v, (list, tuple)) and len(v) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        if not all(math.isfinite(x) and x >= 0 for x in v):
            raise BudgetError(f"{where}: sigma must be finite and non-negative, got {v!r}")
        return Sigma(float(v[0]), float(v[1]))
    raise BudgetError(f"{where}: sigma must be null, a number or [direction, roll], got {v!r}")


def _per_variant(v, variants: list[str], where: str, conv) -> dict:
    if isinstance(v, dict):
        unknown = set(v) - set(variants)
        if unknown:
            raise BudgetError(f"{where}: unknown variant(s) {sorted(unknown)}; "
                              f"variants are {variants}")
        missing = [k for k in variants if k not in v]
        if missing:
            raise BudgetError(f"{where}: value missing for variant(s) {missing}")
        return {k: conv(v[k], f"{where}[{k}]") for k in variants}
    val = conv(v, where)
    return {k: val for k in variants}


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise BudgetError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def budget_from_dict(doc: Mapping) -> Budget:
    """Build and validate a budget from a parsed JSON document (``resources/paper_tables.json``).

    Raises :class:`BudgetError` naming the offending result / component.
    """
    if not isinstance(doc, Mapping):
        raise BudgetError("budget document must be a JSON object")
    if doc.get("format") != "staralign.budget":
        raise BudgetError(f"not a budget document: format is {doc.get('format')!r}, "
                          "expected 'staralign.budget'")
    if doc.get("version") != 1:
        raise BudgetError(f"unsupported budget version {doc.get('version')!r} (expected 1)")
    variants = doc.get("variants") or ["nominal"]
    if not (isinstance(variants, list) and variants and all(isinstance(v, str) for v in variants)
            and len(set(variants)) == len(variants)):
        raise BudgetError("variants must be a non-empty list of distinct names")
    params: dict[str, dict[str, float]] = {}
    docs: dict[str, str] = {}
    for name, p in (doc.get("params") or {}).items():
        val = p.get("value") if isinstance(p, Mapping) else p
        params[name] = _per_variant(val, variants, f"param {name!r}", _number)
        if isinstance(p, Mapping) and p.get("doc"):
            docs[name] = str(p["doc"])
    raw_results = doc.get("results")
    if not isinstance(raw_results, list) or not raw_results:
        raise BudgetError("budget has no results list")
    results: dict[str, Result] = {}
    for i, r in enumerate(raw_results):
        if not isinstance(r, Mapping) or not isinstance(r.get("id"), str) or not r["id"]:
            raise BudgetError(f"result #{i}: needs a string 'id'")
        rid = r["id"]
        where = f"result {rid!r}"
        if "." in rid or "=" in rid:
            raise BudgetError(f"{where}: ids may not contain '.' or '='")
        if rid in results:
            raise BudgetError(f"{where}: duplicate id")
        rule = r.get("rule", "sum")
        if rule not in RESULT_RULES:
            raise BudgetError(f"{where}: unknown rule {rule!r} (known: {', '.join(RESULT_RULES)})")
        table = r.get("table")
        if isinstance(table, bool) or not isinstance(table, int):
            raise BudgetError(f"{where}: 'table' must be an integer")
        comps = []
        seen = set()
        for j, c in enumerate(r.get("components") or []):
            if not isinstance(c, Mapping) or not isinstance(c.get("id"), str) or not c["id"]:
                raise BudgetError(f"{where}: component #{j} needs a string 'id'")
            cid = c["id"]
            cw = f"result {rid!r} component {cid!r}"
            if "." in cid or "=" in cid:
                raise BudgetError(f"{cw}: ids may not contain '.' or '='")
            if cid in seen:
                raise BudgetError(f"{cw}: duplicate component id")
            seen.add(cid)
            n = _number(c.get("n", 1), f"{cw} n")
            if n < 0:
                raise BudgetError(f"{cw}: n must be non-negative, got {n}")
            model = c.get("model")
            if model is not None:
                if not isinstance(model, Mapping) or model.get("rule") not in LEAF_RULES:
                    raise BudgetError(f"{cw}: model must be an object with rule one of "
                                      f"{LEAF_RULES}, got {model!r}")
                _check_leaf(model, cw, params)
            n_model = c.get("n_model")
            if n_model is not None:
                if not (isinstance(n_model, list) and all(isinstance(x, str) for x in n_model)):
                    raise BudgetError(f"{cw}: n_model must be a list of parameter names")
                for pn in n_model:
                    if pn not in params:
                        raise BudgetError(f"{cw}: n_model names unknown parameter {pn!r}")
                n_model = tuple(n_model)
            ref = c.get("ref")
            if ref is not None and not isinstance(ref, str):
                raise BudgetError(f"{cw}: ref must be a result id")
            comps.append(Component(
                id=cid, name=str(c.get("name", cid)), n=n,
                sigma=_per_variant(c.get("sigma"), variants, f"{cw} sigma", _sigma_value),
                ref=ref, model=dict(model) if model else None, n_model=n_model,
                text=c.get("text")))
        mr = r.get("model_repeats")
        if mr is not None and mr not in params:
            raise BudgetError(f"{where}: model_repeats names unknown parameter {mr!r}")
        res = Result(id=rid, table=table, item=str(r.get("item", rid)), rule=rule,
                     printed=_per_variant(r.get("printed"), variants, f"{where} printed",
                                          _sigma_value),
                     components=comps, note=r.get("note"), model_repeats=mr)
        if rule in ("internal_frame", "star_tracker"):
            for pn in ("fov_deg",) + (("resolution_arcsec", "tracker_fraction")
                                      if rule == "star_tracker" else ()):
                if pn not in params:
                    raise BudgetError(f"{where}: rule {rule!r} needs parameter {pn!r}")
        if rule == "internal_frame":
            ns = {c.n for c in comps}
            if len(ns) != 1:
                raise BudgetError(f"{where}: rule 'internal_frame' needs components with one "
                                  f"common n (the number of points), got {sorted(ns)}")
        results[rid] = res
    for res in results.values():
        for c in res.components:
            if c.ref is not None and c.ref not in results:
                raise BudgetError(f"result {res.id!r} component {c.id!r}: ref {c.ref!r} "
                                  "is not a result of this budget")
    b = Budget(variants=list(variants), params=params, results=results,
               title=str(doc.get("title", "")), source=str(doc.get("source", "")),
               param_docs=docs, variant_notes=dict(doc.get("variant_notes") or {}))
    for rid in results:  # cycle check
        _walk_refs(b, rid, ())
    return b


def _check_leaf(model: Mapping, where: str, params: Mapping) -> None:
    if model["rule"] == "fraction":
        for key in ("param", "divisor_param"):
            if model.get(key) not in params:
                raise BudgetError(f"{where}: fraction rule needs {key!r} naming a parameter")
    else:
        for key in ("max_um", "length_mm"):
            v = model.get(key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0:
                raise BudgetError(f"{where}: tolerance rule needs a positive {key!r}")
        if model.get("axes") not in ("xy", "z", "all"):
            raise BudgetError(f"{where}: tolerance rule axes must be 'xy', 'z' or 'all'")
        if "tolerance_k" not in params:
            raise BudgetError(f"{where}: tolerance rule needs parameter 'tolerance_k'")


def _walk_refs(b: Budget, rid: str, path: tuple[str, ...]) -> None:
    if rid in path:
        raise BudgetError("budget links form a cycle: " + " -> ".join(path + (rid,)))
    for c in b.results[rid].components:
        if c.ref:
            _walk_refs(b, c.ref, path + (rid,))


def load_budget(path: str | pathlib.Path) -> Budget:
    """Read a budget JSON file (``json`` module only) and validate it."""
    p = pathlib.Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BudgetError(f"{p}: not valid JSON: {exc}") from None
    except OSError as exc:
        raise BudgetError(f"cannot read {p}: {exc.strerror or exc}") from None
    return budget_from_dict(doc)


def paper_tables_path() -> pathlib.Path:
    """Location of the shipped ``paper_tables.json`` (package ``staralign.resources``)."""
    from importlib.resources import files

    return pathlib.Path(str(files("staralign.resources") / "paper_tables.json"))


def paper_budget() -> Budget:
    """The paper's Tables 3-6 as one linked budget."""
    return load_budget(paper_tables_path())


# --------------------------------------------------------------------------- evaluation

class _Evaluator:
    def __init__(self, budget: Budget, variant: str, mode: str):
        if variant not in budget.variants:
            raise BudgetError(f"unknown variant {variant!r}; variants are {budget.variants}")
        self.b, self.v, self.mode = budget, variant, mode
        self.cache: dict[str, Sigma | None] = {}

    def p(self, name: str) -> float:
        return self.b.param(name, self.v)

    def leaf(self, c: Component, where: str) -> Sigma:
        m = c.model
        if m["rule"] == "fraction":
            div = self.p(m["divisor_param"])
            if div <= 0:
                raise BudgetError(f"{where}: divisor {m['divisor_param']} must be positive")
            return Sigma.one(self.p(m["param"]) / div)
        k = self.p("tolerance_k")
        if k <= 0:
            raise BudgetError(f"{where}: tolerance_k must be positive")
        ang = (m["max_um"] * 1e-3 / m["length_mm"]) / ARCSEC / k
        return {"xy": Sigma(ang, 0.0), "z": Sigma(0.0, ang), "all": Sigma.one(ang)}[m["axes"]]

    def comp(self, r: Result, c: Component) -> tuple[float, Sigma | None]:
        where = f"result {r.id!r} component {c.id!r}"
        if self.mode == "printed":
            s = c.sigma[self.v]
            if s is None and c.model is not None:
                s = self.leaf(c, where)
            return c.n, s
        n = c.n
        if c.n_override is not None:
            n = c.n_override
        elif c.n_model:
            n = float(np.prod([self.p(pn) for pn in c.n_model]))
        if c.override is not None:
            return n, c.override
        if c.ref is not None:
            return n, self.total(c.ref)
        if c.model is not None:
            return n, self.leaf(c, where)
        return n, c.sigma[self.v]

    def total(self, rid: str) -> Sigma | None:
        if rid in self.cache:
            return self.cache[rid]
        r = self.b.result(rid)
        if self.mode == "model" and r.override is not None:
            out = r.override
        else:
            out = self._rule(r)
            if out is not None and self.mode == "model" and r.model_repeats:
                m = self.p(r.model_repeats)
                if m <= 0:
                    raise BudgetError(f"result {rid!r}: {r.model_repeats} must be positive")
                out = out.scaled(1.0 / math.sqrt(m))
        self.cache[rid] = out
        return out

    def _rule(self, r: Result) -> Sigma | None:
        fov = self.p("fov_deg") * DEG if r.rule != "sum" else None
        if r.rule == "sum":
            return combine(self.comp(r, c) for c in r.components)
        if r.rule == "star_tracker":
            return star_tracker_sigma(self.p("resolution_arcsec"), fov,
                                      self.p("tracker_fraction"))
        # internal_frame
        terms = [self.comp(r, c) for c in r.components]
        n = terms[0][0]
        if any(abs(t[0] - n) > 1e-12 for t in terms):
            raise BudgetError(f"result {r.id!r}: components disagree on the number of points")
        per_point = math.sqrt(sum(s.xy ** 2 for _, s in terms if s is not None))
        if self.mode == "model" and self.b.params.get("exact_roll", {}).get(self.v, 0):
            points = int(round(self.p("points")))
            repeats = n / points if points else 1.0
            dirs = cross_directions(points, self.p("step_deg"))
            sx, sy, sz = vector_lsq_sigmas(dirs, per_point * ARCSEC) / ARCSEC
            k = 1.0 / math.sqrt(repeats)
            return Sigma(math.sqrt((sx ** 2 + sy ** 2) / 2) * k, sz * k)
        return internal_frame_sigma(per_point, 0.0, n, fov)


def evaluate(budget: Budget, variant: str, mode: str = "model") -> dict[str, Sigma | None]:
    """All totals for one variant: ``mode="printed"`` from each table's printed components,
    ``mode="model"`` through the links with what-ifs applied."""
    if mode not in ("printed", "model"):
        raise BudgetError(f"mode must be 'printed' or 'model', got {mode!r}")
    ev = _Evaluator(budget, variant, mode)
    return {rid: ev.total(rid) for rid in budget.results}


def component_values(budget: Budget, rid: str, variant: str, mode: str = "model"):
    """``[(component, n, sigma)]`` of one result as the evaluator uses them."""
    ev = _Evaluator(budget, variant, mode)
    r = budget.result(rid)
    return [(c, *ev.comp(r, c)) for c in r.components]


@dataclass
class Row:
    table: int
    id: str
    item: str
    variant: str | None
    computed: Sigma | None  #: from the table's own printed components
    printed: Sigma | None
    model: Sigma | None  #: linked model (what-ifs applied)
    baseline: Sigma | None  #: linked model without what-ifs
    flag: bool
    diff: tuple[float, float] | None  #: printed - computed (xy, z)
    expected: Sigma | None  #: computed rounded up at the printed precision
    note: str | None = None

    def as_json(self) -> dict:
        def part(s, i):
            return None if s is None else round(s.as_list()[i], 6)
        return {
            "table": self.table, "id": self.id, "item": self.item, "variant": self.variant,
            "sigma_xy": part(self.computed, 0), "sigma_z": part(self.computed, 1),
            "printed_xy": part(self.printed, 0), "printed_z": part(self.printed, 1),
            "flag": self.flag,
            "diff_xy": None if self.diff is None else round(self.diff[0], 6),
            "diff_z": None if self.diff is None else round(self.diff[1], 6),
            "rounded_up_xy": part(self.expected, 0), "rounded_up_z": part(self.expected, 1),
            "model_xy": part(self.model, 0), "model_z": part(self.model, 1),
            "baseline_xy": part(self.baseline, 0), "baseline_z": part(self.baseline, 1),
        }


def check_printed(computed: Sigma | None, printed: Sigma | None):
    """``(flag, diff, expected)``: flag when the printed figure is not the computed one rounded
    up at the printed figure's own precision (``diff`` = printed - computed)."""
    if printed is None or computed is None:
        return (printed is not None) != (computed is not None), None, None
    exp = Sigma(rounded_up(computed.xy, _decimals(printed.xy)),
                rounded_up(computed.z, _decimals(printed.z)))
    flag = abs(exp.xy - printed.xy) > 1e-9 or abs(exp.z - printed.z) > 1e-9
    return flag, (printed.xy - computed.xy, printed.z - computed.z), exp


def budget_rows(budget: Budget, baseline: Budget | None = None) -> list[Row]:
    """One row per result and variant (one row with ``variant=None`` when nothing differs
    between variants), Tables in order 3, 4, 5, 6."""
    baseline = baseline or budget
    per = {v: (evaluate(budget, v, "printed"), evaluate(budget, v, "model"),
               evaluate(baseline, v, "model")) for v in budget.variants}
    rows = []
    for rid in sorted(budget.results, key=lambda k: (budget.results[k].table,
                                                     list(budget.results).index(k))):
        r = budget.results[rid]
        vals = {v: (per[v][0][rid], r.printed[v], per[v][1][rid], per[v][2][rid])
                for v in budget.variants}
        same = all(vals[v] == vals[budget.variants[0]] for v in budget.variants)
        for v in ([budget.variants[0]] if same else budget.variants):
            comp, pr, mod, base = vals[v]
            flag, diff, exp = check_printed(comp, pr)
            rows.append(Row(r.table, rid, r.item, None if same else v, comp, pr, mod, base,
                            flag, diff, exp, r.note))
    return rows


# --------------------------------------------------------------------------- what-if

def parse_sigma_text(text: str, where: str) -> Sigma:
    t = text.strip().replace('"', "")
    try:
        if "/" in t:
            a, b = t.split("/", 1)
            s = Sigma(float(a), float(b))
        else:
            s = Sigma.one(float(t))
    except ValueError:
        raise BudgetError(f"{where}: cannot read {text!r} as a sigma "
                          "(expected e.g. 2 or 7/28, arcsec)") from None
    if not (math.isfinite(s.xy) and math.isfinite(s.z)) or s.xy < 0 or s.z < 0:
        raise BudgetError(f"{where}: sigma must be finite and non-negative")
    return s


def apply_overrides(budget: Budget, settings: Sequence[str]) -> Budget:
    """Return a copy of ``budget`` with what-ifs applied. Each setting is ``PATH=VALUE``:

    * ``PARAM=X`` or ``PARAM@VARIANT=X`` - a parameter (``points=26``, ``fov_deg=20``,
      ``resolution_arcsec@high=50``, ``repeats=3``, ``exact_roll=1``);
    * ``RESULT=S`` - fix a result's total (``theodolite=2``, ``mount_frame=5/20``);
    * ``RESULT.COMPONENT=S`` - fix a component's sigma (``theodolite.circle=1``);
    * ``RESULT.COMPONENT.n=X`` - a component's count (``transition6.theodolite.n=12``).

    ``S`` is one value (all axes) or ``direction/roll`` in arcsec. Only the linked model changes;
    the comparison with the printed tables always uses the printed components.
    """
    b = copy.deepcopy(budget)
    for s in settings:
        if "=" not in s:
            raise BudgetError(f"what-if {s!r}: expected PATH=VALUE")
        path, value = (x.strip() for x in s.split("=", 1))
        variant = None
        if "@" in path:
            path, variant = path.split("@", 1)
            if variant not in b.variants:
                raise BudgetError(f"what-if {s!r}: unknown variant {variant!r}; "
                                  f"variants are {b.variants}")
        parts = path.split(".")
        if len(parts) == 1 and parts[0] in b.params:
            try:
                x = float(value)
            except ValueError:
                raise BudgetError(f"what-if {s!r}: parameter value must be a number") from None
            if not math.isfinite(x):
                raise BudgetError(f"what-if {s!r}: parameter value must be finite")
            for v in ([variant] if variant else b.variants):
                b.params[parts[0]][v] = x
        elif variant is not None:
            raise BudgetError(f"what-if {s!r}: '@variant' applies to parameters only")
        elif len(parts) == 1:
            if parts[0] not in b.results:
                raise BudgetError(f"what-if {s!r}: {parts[0]!r} is neither a parameter "
                                  f"({', '.join(b.params)}) nor a result "
                                  f"({', '.join(b.results)})")
            b.results[parts[0]].override = parse_sigma_text(value, f"what-if {s!r}")
        elif len(parts) == 2:
            c = b.result(parts[0]).component(parts[1])
            c.override = parse_sigma_text(value, f"what-if {s!r}")
        elif len(parts) == 3 and parts[2] == "n":
            c = b.result(parts[0]).component(parts[1])
            try:
                c.n_override = float(value)
            except ValueError:
                raise BudgetError(f"what-if {s!r}: n must be a number") from None
            if not math.isfinite(c.n_override) or c.n_override < 0:
                raise BudgetError(f"what-if {s!r}: n must be finite and non-negative")
        else:
            raise BudgetError(f"what-if {s!r}: path must be PARAM, RESULT, RESULT.COMPONENT or "
                              "RESULT.COMPONENT.n")
        b.applied.append(s)
    return b


# --------------------------------------------------------------------------- roll rule check

def cross_directions(n_points: int, step_deg: float = 1.0) -> np.ndarray:
    """Unit directions (internal frame, boresight +Z) of a crosshair scan: two perpendicular
    lines through the boresight, ``ceil(n/2)`` nodes along X and ``floor(n/2)`` along Y,
    ``step_deg`` apart and centred (for 14 points: -3..+3 deg on each arm, the centre node
    taken on both)."""
    if n_points < 2:
        raise BudgetError(f"a crosshair needs at least 2 points, got {n_points}")
    out = []
    for axis, m in ((0, (n_points + 1) // 2), (1, n_points // 2)):
        for j in range(m):
            a = (j - (m - 1) / 2.0) * step_deg * DEG
            v = np.array([0.0, 0.0, 1.0])
            v[axis] = math.tan(a)
            out.append(v / np.linalg.norm(v))
    return np.array(out)


def edge_directions(n_points: int, fov_deg: float) -> np.ndarray:
    """``n_points`` directions evenly spaced on the edge of the field of view (half-angle
    ``fov_deg/2`` from the boresight): the geometry the paper's roll rule assumes."""
    r = fov_deg * DEG / 2.0
    az = 2 * math.pi * np.arange(n_points) / n_points
    return np.column_stack([math.sin(r) * np.cos(az), math.sin(r) * np.sin(az),
                            np.full(n_points, math.cos(r))])


def disk_directions(n_points: int, fov_deg: float) -> np.ndarray:
    """``n_points`` directions spread evenly over the whole field-of-view disk (Vogel spiral),
    as the stars a tracker sees."""
    k = np.arange(n_points) + 0.5
    rho = fov_deg * DEG / 2.0 * np.sqrt(k / n_points)
    az = k * math.pi * (3 - math.sqrt(5))
    return np.column_stack([np.sin(rho) * np.cos(az), np.sin(rho) * np.sin(az), np.cos(rho)])


def vector_lsq_information(directions, sigma: float) -> np.ndarray:
    """Fisher information of a small rotation from unit-vector observations, each with
    isotropic error ``sigma`` (rad) per axis across the vector: ``sum (I - r r^T) / sigma^2``."""
    r = np.asarray(directions, dtype=float)
    r = r / np.linalg.norm(r, axis=1, keepdims=True)
    info = len(r) * np.eye(3) - r.T @ r
    return info / sigma ** 2


def vector_lsq_sigmas(directions, sigma: float) -> np.ndarray:
    """Exact per-axis 1-sigma (rad) of the least-squares rotation from the information matrix."""
    cov = np.linalg.inv(vector_lsq_information(directions, sigma))
    return np.sqrt(np.diag(cov))


@dataclass
class RollCheck:
    layout: str
    n_points: int
    fov_deg: float
    sigma_point: float  #: arcsec, per vector
    exact_xy: float  #: arcsec (RMS of X and Y)
    exact_z: float
    rule_z: float  #: exact_xy * 2/phi
    rule_xy: float  #: sigma_point / sqrt(n)

    @property
    def ratio(self) -> float:
        """exact roll sigma / the rule's."""
        return self.exact_z / self.rule_z

    def as_json(self) -> dict:
        return {"layout": self.layout, "n_points": self.n_points, "fov_deg": self.fov_deg,
                "sigma_point": self.sigma_point, "rule_xy": self.rule_xy,
                "exact_xy": self.exact_xy, "exact_z": self.exact_z, "rule_z": self.rule_z,
                "exact_over_rule_z": self.ratio}


def roll_check(layout: str, n_points: int, fov_deg: float, sigma_point: float = 1.0,
               step_deg: float = 1.0) -> RollCheck:
    """Compare the paper's ``sigma_z ~ sigma_xy * 2/phi`` with the exact least-squares sigmas
    for a layout ``"cross"`` (crosshair ``step_deg`` apart), ``"edge"`` (on the FOV edge) or
    ``"disk"`` (spread over the FOV); ``sigma_point`` in arcsec."""
    if layout == "cross":
        dirs = cross_directions(n_points, step_deg)
    elif layout == "edge":
        dirs = edge_directions(n_points, fov_deg)
    elif layout == "disk":
        dirs = disk_directions(n_points, fov_deg)
    else:
        raise BudgetError(f"unknown layout {layout!r} (cross, edge, disk)")
    sx, sy, sz = (float(x) for x in vector_lsq_sigmas(dirs, sigma_point * ARCSEC) / ARCSEC)
    exy = math.sqrt((sx ** 2 + sy ** 2) / 2)
    fov = fov_deg * DEG
    return RollCheck(layout, n_points, float(fov_deg), float(sigma_point), exy, sz, exy * 2 / fov,
                     sigma_point / math.sqrt(n_points))


def standard_roll_checks(sigma_point: float = math.sqrt(3.0 ** 2 + 1.0 ** 2)) -> list[RollCheck]:
    """The comparison shown by ``staralign budget``: crosshairs of 14 and 26 points 1 deg apart,
    14 points on the FOV edge and 14 spread over the FOV, for 20 and 10 deg fields of view."""
    out = []
    for fov in (20.0, 10.0):
        for layout, n in (("cross", 14), ("cross", 26), ("edge", 14), ("disk", 14)):
            out.append(roll_check(layout, n, fov, sigma_point))
    return out
