"""Campaign files: load, validate, expand into runs.

A campaign is a TOML file (campaigns/NAME.toml)::

    [campaign]
    name = "mdes_sweep"                  # the output folder: runs/campaigns/NAME
    description = "..."
    scenario = "fig4_mdes_1_unsat"       # the base scenario (name or path); a grid may vary it
    duration_s = 20.0                    # per run (default: the scenario's)
    seed = 2026                          # master seed: every run's draws and noise seed derive from it
    samples = 1                          # Monte Carlo samples per grid point
    noise_seed = "fixed"                 # "fixed": the scenario's plant.seed; "per_run": a seed per run
    metrics = ["contact_time_s", "pass_imp_object"]   # columns of the report (the table has them all)
    keep_logs = false                    # keep telemetry.lcmlog and bus.log of every run
    paired = false                       # common random numbers: sample j draws the same at every grid point

    [grid]                               # full factorial over dotted scenario keys
    "controller.desired_mass_kg" = [0.15, 0.2, 0.5, 1.0]
    scenario = ["fig4_mdes_1_unsat", "fig5_mdes_0p15_unsat"]     # the base scenario itself

    [random]                             # drawn per sample; array keys: each element drawn
    "plant_truth.base_mass_scale" = { dist = "uniform", low = 0.9, high = 1.1 }
    "plant_truth.link_inertia_scale" = { dist = "normal", mean = 1.0, std = 0.05 }
    "controller.stiffness_N_per_m" = { dist = "uniform", low = -0.1, high = 0.1, relative = true }

An explicit run list instead of (or times) the grid: each ``[[run]]`` names its base scenario, the
keys it sets, and labels that its record carries (what a report reads: the case, the reading);
``[labels]`` are carried by every run. With a run list, ``campaign.scenario`` is not needed and
``grid.scenario`` is not allowed (each run names its scenario); a grid and samples multiply
each entry::

    [labels]
    reading = "trace"

    [[run]]
    name = "fig4_mdes_1_unsat_trace_cmcontact"     # the run's folder (runs/NAME) and its name
    scenario = "fig4_mdes_1_unsat"
    description = "the wall on the object's CM"    # the run's scenario description (optional)
    set = { "obstacle.x_m" = 2.9, "obstacle.contact_point" = "cm" }
    labels = { case = "fig4_mdes_1" }

A named run's folder is its name when the entry is one run, else ``NAME.rNNNN``.

Run options are what a run does beside its scenario (run_stack's options, ``OPTIONS``): a
[[run]]'s ``options = { faults = "SENSOR_NAV:drop:0.01", attack = "replay:SYNC:1000",
restart_controller_at_s = 4.0, lockstep_timeout_s = 0.05 }``, or a grid axis over one,
``"options.faults" = ["", "..."]``. ``[campaign] mode = "realtime"`` runs the campaign in real time,
one run at a time (a run's timing is part of what it measures); the default is lockstep.
``plots = true`` keeps each run's plots and summary.json (mic_sffr/report/plot_run.py), as make run does.

``relative = true`` draws a fraction d and sets base * (1 + d). Dotted keys name scenario
keys (``appendage[1].link_mass_kg`` indexes an array of tables); a key that the base scenario
does not have is an error naming the campaign file and the key, at load time. Values are
checked when a run starts, by the scenario validator: a bad value fails that run (its error
in the table), and the campaign goes on.

Runs are numbered in a fixed order (grid points in key order, then samples); run i draws from
``numpy.random.default_rng([seed, i])``, so a campaign gives the same runs every time and any
run can be made again from its number alone. With ``paired = true`` (a comparison: the same
model errors for every law) sample j draws from ``default_rng([seed, j])`` at every grid point,
and the runs are numbered sample first (sample 0 at every grid point, then sample 1, ...), so
the first k * points runs (``--only 0-N``) hold the same k samples for every grid point.
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mic_sffr.scenario import scenario as sc

REPO = Path(__file__).resolve().parents[3]
CAMPAIGN_DIR = REPO / "campaigns"

_CAMPAIGN_KEYS = {"name": str, "description": str, "scenario": str, "duration_s": (int, float), "seed": int,
                  "samples": int, "noise_seed": str, "metrics": list, "keep_logs": bool, "paired": bool,
                  "mode": str, "plots": bool}
#: run options (run_stack's, beside the scenario): a [[run]]'s ``options`` table or a grid axis
#: ``"options.NAME"``; name -> (type, run_stack option)
OPTIONS = {"faults": (str, "--faults"), "attack": (str, "--attack"),
           "restart_controller_at_s": ((int, float), "--restart-controller-at"),
           "lockstep_timeout_s": ((int, float), "--lockstep-timeout-s")}
MODES = ("lockstep", "realtime")
_REQUIRED = ("name", "seed")
_RUN_KEYS = {"name": str, "scenario": str, "description": str, "set": dict, "labels": dict, "options": dict}
_DISTS = {"uniform": ("low", "high"), "normal": ("mean", "std")}
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
_SEG = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


class CampaignError(ValueError):
    """A campaign file is unreadable or wrong; the message names the file and the key."""


@dataclass(frozen=True)
class Draw:
    dist: str
    a: float              # low / mean
    b: float              # high / std
    relative: bool = False


@dataclass
class Campaign:
    path: Path
    name: str
    description: str
    scenario: str
    duration_s: float | None
    seed: int
    samples: int
    noise_seed: str
    metrics: list[str]
    keep_logs: bool
    grid: dict[str, list]                 # dotted key -> values ("scenario" = the base scenario)
    random: dict[str, Draw]
    raw: dict = field(repr=False, default_factory=dict)
    paired: bool = False
    entries: list["Entry"] = field(default_factory=list)   # the [[run]] list; empty: the grid alone
    labels: dict = field(default_factory=dict)              # [labels]: carried by every run
    mode: str = "lockstep"                                  # lockstep, or realtime (one run at a time)
    plots: bool = False                                     # each run's plots (mic_sffr/report/plot_run.py) and summary.json

    @property
    def scenarios(self) -> list[str]:
        """The base scenarios the campaign runs."""
        if self.entries:
            return list(dict.fromkeys(e.scenario for e in self.entries))
        return list(self.grid.get("scenario", [self.scenario]))

    @property
    def n_runs(self) -> int:
        n = self.samples * max(1, len(self.entries))
        for v in self.grid.values():
            n *= len(v)
        return n


@dataclass(frozen=True)
class Entry:
    """One ``[[run]]`` of a run list: a name, a base scenario, the keys it sets, its labels."""
    name: str
    scenario: str
    set: dict
    labels: dict
    description: str | None = None
    options: dict = field(default_factory=dict)


@dataclass
class RunSpec:
    """One run of a campaign: its number, the base scenario, the parameters it sets
    (dotted key -> value), and its seed; a run of a run list also its name, labels (the
    campaign's and the entry's) and description."""
    index: int
    scenario: str
    params: dict
    seed: int
    name: str | None = None
    labels: dict = field(default_factory=dict)
    description: str | None = None
    duration_s: float | None = None      # the campaign's run length (None: the scenario's)
    entry: str | None = None             # the [[run]] it comes from
    entry_set: tuple = ()                # the keys that entry sets (its variant's, not a grid's)
    options: dict = field(default_factory=dict)   # run options (OPTIONS): the entry's and a grid's
    mode: str = "lockstep"

    @property
    def run_id(self) -> str:
        return self.name or f"r{self.index:04d}"

    def record(self, campaign: "Campaign") -> dict:
        """What the run is, as its result.json keeps it and a report reads it (never from a
        file or folder name): campaign, name, base scenario, parameters, labels, seed."""
        return dict(campaign=campaign.name, name=self.run_id, entry=self.entry, entry_set=list(self.entry_set),
                    index=self.index, scenario=self.scenario, params=self.params, options=self.options,
                    mode=self.mode, labels=self.labels, seed=self.seed)

    def argv(self) -> list[str]:
        """The run options as run_stack arguments."""
        out: list[str] = []
        for k, v in self.options.items():
            out += [OPTIONS[k][1], repr(float(v)) if OPTIONS[k][0] != str else str(v)]
        return out

    def key(self) -> str:
        """A digest of what the run is: a finished run is reused only while it matches."""
        what = dict(scenario=self.scenario, params=self.params, seed=self.seed)
        if self.duration_s is not None:
            what["duration_s"] = self.duration_s
        if self.options:
            what["options"] = self.options
        if self.mode != "lockstep":
            what["mode"] = self.mode
        blob = json.dumps(what, sort_keys=True, default=float)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def resolve_path(name_or_path: str) -> Path:
    s = str(name_or_path)
    if "/" in s or s.endswith(".toml") and Path(s).is_file():
        return Path(s).resolve()
    return (CAMPAIGN_DIR / (s if s.endswith(".toml") else f"{s}.toml")).resolve()


def _display(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(REPO))
    except ValueError:
        return str(p)


def parse_key(dotted: str) -> list[str | int]:
    """'appendage[1].link_mass_kg' -> ['appendage', 1, 'link_mass_kg']; ValueError when malformed."""
    out: list[str | int] = []
    for seg in dotted.split("."):
        m = _SEG.match(seg)
        if not m:
            raise ValueError(f"malformed key segment {seg!r} (want name or name[index])")
        out.append(m.group(1))
        if m.group(2) is not None:
            out.append(int(m.group(2)))
    return out


def _lookup(data, path: list) -> object:
    d = data
    for k in path:
        d = d[k]
    return d


def _set(data, path: list, value) -> None:
    d = data
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _leaves(d, prefix="") -> list[str]:
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _leaves(v, f"{prefix}.{k}" if prefix else k)
    elif isinstance(d, list) and d and isinstance(d[0], dict):
        for i, v in enumerate(d):
            out += _leaves(v, f"{prefix}[{i}]")
    else:
        out.append(prefix)
    return out


def check_key(where: str, dotted: str, data: dict) -> list:
    """The parsed path of a scenario key, or CampaignError naming ``where`` and the key."""
    try:
        path = parse_key(dotted)
        v = _lookup(data, path)
    except (ValueError, KeyError, IndexError, TypeError) as e:
        close = difflib.get_close_matches(dotted, _leaves(data), n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        detail = f": {e}" if isinstance(e, ValueError) else ""
        raise CampaignError(f"{where}: {dotted!r}: no such key in the scenario{detail}{hint}") from None
    if isinstance(v, dict) or (isinstance(v, list) and v and isinstance(v[0], dict)):
        raise CampaignError(f"{where}: {dotted!r}: is a table, not a value")
    return path


def base_data(scenario: str) -> dict:
    """The merged data of a scenario (its extends chain resolved), as a TOML-shaped dict."""
    data, _origin, _files = sc.load_merged(sc.resolve_path(scenario))
    return data


def load(path_or_name) -> Campaign:
    path = resolve_path(path_or_name)
    disp = _display(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"{disp}: no such campaign file") from None
    except tomllib.TOMLDecodeError as e:
        raise CampaignError(f"{disp}: TOML syntax error: {e}") from None
    for k in raw:
        if k not in ("campaign", "grid", "random", "run", "labels"):
            raise CampaignError(f"{disp}: {k}: unknown table (known: campaign, grid, random, run, labels)")
    c = raw.get("campaign")
    if not isinstance(c, dict):
        raise CampaignError(f"{disp}: campaign: missing table [campaign]")
    for k, v in c.items():
        if k not in _CAMPAIGN_KEYS:
            close = difflib.get_close_matches(k, _CAMPAIGN_KEYS, n=1)
            raise CampaignError(f"{disp}: campaign.{k}: unknown key" + (f" (did you mean {close[0]}?)" if close else ""))
        want = _CAMPAIGN_KEYS[k]
        if not isinstance(v, want) or (want is int and isinstance(v, bool)):
            raise CampaignError(f"{disp}: campaign.{k}: wrong type {type(v).__name__}")
    for k in _REQUIRED + (() if "run" in raw else ("scenario",)):
        if k not in c:
            raise CampaignError(f"{disp}: campaign.{k}: missing" + (" (or a [[run]] list)" if k == "scenario" else ""))
    if not _NAME.match(c["name"]):
        raise CampaignError(f"{disp}: campaign.name: {c['name']!r}: letters, digits, '_', '.', '-' only")
    samples = c.get("samples", 1)
    if samples < 1:
        raise CampaignError(f"{disp}: campaign.samples: must be >= 1, got {samples}")
    if c["seed"] < 0:
        raise CampaignError(f"{disp}: campaign.seed: must be >= 0, got {c['seed']}")
    dur = c.get("duration_s")
    if dur is not None and not dur > 0:
        raise CampaignError(f"{disp}: campaign.duration_s: must be > 0, got {dur}")
    ns = c.get("noise_seed", "fixed")
    if ns not in ("fixed", "per_run"):
        raise CampaignError(f"{disp}: campaign.noise_seed: {ns!r}: want 'fixed' or 'per_run'")
    mode = c.get("mode", "lockstep")
    if mode not in MODES:
        raise CampaignError(f"{disp}: campaign.mode: {mode!r}: want {' or '.join(map(repr, MODES))}")
    metrics = c.get("metrics", [])
    if not all(isinstance(m, str) for m in metrics):
        raise CampaignError(f"{disp}: campaign.metrics: a list of column names")

    grid_raw = raw.get("grid", {})
    rand_raw = raw.get("random", {})
    if not isinstance(grid_raw, dict) or not isinstance(rand_raw, dict):
        raise CampaignError(f"{disp}: grid and random must be tables")
    labels = raw.get("labels", {})
    if not isinstance(labels, dict) or not all(isinstance(v, (str, int, float, bool)) for v in labels.values()):
        raise CampaignError(f"{disp}: labels: a table of names to strings or numbers")
    entries = _entries(disp, raw.get("run"), grid_raw)
    datas = {}
    if entries:
        for e in entries:
            try:
                datas.setdefault(e.scenario, base_data(e.scenario))
            except sc.ScenarioError as err:
                raise CampaignError(f"{disp}: run {e.name!r}: scenario: {err}") from None
            for k in e.set:
                check_key(f"{disp}: run {e.name!r}: set", k, datas[e.scenario])
                if k in grid_raw or k in rand_raw:
                    raise CampaignError(f"{disp}: run {e.name!r}: set: {k!r}: also in [grid] or [random]")
    else:
        scenarios = grid_raw.get("scenario", [c["scenario"]])
        if not isinstance(scenarios, list) or not scenarios or not all(isinstance(s, str) for s in scenarios):
            raise CampaignError(f"{disp}: grid.scenario: a non-empty list of scenario names")
        for s in scenarios:
            try:
                datas[s] = base_data(s)
            except sc.ScenarioError as e:
                raise CampaignError(f"{disp}: {'grid.scenario' if 'scenario' in grid_raw else 'campaign.scenario'}: {e}") from None
    grid: dict[str, list] = {}
    for k, vals in grid_raw.items():
        if k == "scenario":
            grid[k] = list(vals)
            continue
        if not isinstance(vals, list) or not vals:
            raise CampaignError(f"{disp}: grid.{k!r}: a non-empty list of values")
        if k.startswith("options."):
            for v in vals:
                _check_option(f"{disp}: grid", k[len("options."):], v)
            grid[k] = list(vals)
            continue
        for s, d in datas.items():
            check_key(f"{disp}: grid", k, d)
        grid[k] = list(vals)
    random: dict[str, Draw] = {}
    for k, spec in rand_raw.items():
        where = f"{disp}: random.{k!r}"
        if k in grid:
            raise CampaignError(f"{where}: also in [grid]")
        for s, d in datas.items():
            check_key(f"{disp}: random", k, d)
        if not isinstance(spec, dict) or spec.get("dist") not in _DISTS:
            raise CampaignError(f"{where}: want {{ dist = \"uniform\", low, high }} or {{ dist = \"normal\", mean, std }}")
        names = _DISTS[spec["dist"]]
        extra = set(spec) - {"dist", "relative", *names}
        if extra:
            raise CampaignError(f"{where}: unknown field(s) {sorted(extra)} for dist {spec['dist']!r}")
        try:
            a, b = (float(spec[n]) for n in names)
        except KeyError as e:
            raise CampaignError(f"{where}: missing {e.args[0]!r}") from None
        except (TypeError, ValueError):
            raise CampaignError(f"{where}: {names[0]} and {names[1]} must be numbers") from None
        if spec["dist"] == "uniform" and not a <= b:
            raise CampaignError(f"{where}: low must be <= high, got {a} > {b}")
        if spec["dist"] == "normal" and not b >= 0:
            raise CampaignError(f"{where}: std must be >= 0, got {b}")
        rel = spec.get("relative", False)
        if not isinstance(rel, bool):
            raise CampaignError(f"{where}: relative: true or false")
        random[k] = Draw(spec["dist"], a, b, rel)
    return Campaign(path=path, name=c["name"], description=c.get("description", ""),
                    scenario=c.get("scenario", entries[0].scenario if entries else ""),
                    duration_s=float(dur) if dur is not None else None, seed=c["seed"], samples=samples,
                    noise_seed=ns, metrics=list(metrics), keep_logs=c.get("keep_logs", False),
                    grid=grid, random=random, raw=raw, paired=c.get("paired", False), entries=entries,
                    labels=dict(labels), mode=mode, plots=c.get("plots", False))


def _check_option(where: str, name: str, value) -> None:
    if name not in OPTIONS:
        close = difflib.get_close_matches(name, OPTIONS, n=1)
        raise CampaignError(f"{where}: options.{name}: unknown run option (known: {', '.join(OPTIONS)})"
                            + (f" (did you mean {close[0]}?)" if close else ""))
    want = OPTIONS[name][0]
    if not isinstance(value, want) or isinstance(value, bool):
        raise CampaignError(f"{where}: options.{name}: wrong type {type(value).__name__}")


def _entries(disp: str, runs, grid_raw: dict) -> list[Entry]:
    """The [[run]] list, checked: names unique and fit for a folder, scenario given, tables typed."""
    if runs is None:
        return []
    if not isinstance(runs, list) or not runs or not all(isinstance(r, dict) for r in runs):
        raise CampaignError(f"{disp}: run: a non-empty array of tables ([[run]])")
    if "scenario" in grid_raw:
        raise CampaignError(f"{disp}: grid.scenario: not with a [[run]] list (each run names its scenario)")
    out, seen = [], set()
    for i, r in enumerate(runs):
        where = f"{disp}: run[{i}]" + (f" {r['name']!r}" if isinstance(r.get("name"), str) else "")
        for k, v in r.items():
            if k not in _RUN_KEYS:
                close = difflib.get_close_matches(k, _RUN_KEYS, n=1)
                raise CampaignError(f"{where}: {k}: unknown key" + (f" (did you mean {close[0]}?)" if close else ""))
            if not isinstance(v, _RUN_KEYS[k]):
                raise CampaignError(f"{where}: {k}: wrong type {type(v).__name__}")
        for k in ("name", "scenario"):
            if k not in r:
                raise CampaignError(f"{where}: {k}: missing")
        if not _NAME.match(r["name"]):
            raise CampaignError(f"{where}: name: letters, digits, '_', '.', '-' only")
        if r["name"] in seen:
            raise CampaignError(f"{where}: name: a second run of that name")
        seen.add(r["name"])
        lab = r.get("labels", {})
        if not all(isinstance(v, (str, int, float, bool)) for v in lab.values()):
            raise CampaignError(f"{where}: labels: a table of names to strings or numbers")
        for k, v in r.get("options", {}).items():
            _check_option(where, k, v)
        out.append(Entry(r["name"], r["scenario"], dict(r.get("set", {})), dict(lab), r.get("description"),
                         dict(r.get("options", {}))))
    return out


def _draw(rng: np.random.Generator, d: Draw, base):
    def one(b):
        x = rng.uniform(d.a, d.b) if d.dist == "uniform" else rng.normal(d.a, d.b)
        return float(b * (1.0 + x)) if d.relative else float(x)
    if isinstance(base, list):
        return [one(b) for b in base]
    return one(base)


def expand(c: Campaign) -> list[RunSpec]:
    """Every run of the campaign, in its fixed order: for a run list, entry by entry, each
    times the grid's points and the samples."""
    keys = list(c.grid)
    points = [dict(zip(keys, p)) for p in itertools.product(*(c.grid[k] for k in keys))] if keys else [{}]
    if c.entries:
        points = [dict(e.set, **p, _entry=e) for e in c.entries for p in points]
    datas: dict[str, dict] = {}
    order = ([(p, j) for j in range(c.samples) for p in range(len(points))] if c.paired
             else [(p, j) for p in range(len(points)) for j in range(c.samples)])
    per_entry = len(points) * c.samples // max(1, len(c.entries))
    out = []
    for i, (ip, j) in enumerate(order):
        fixed = dict(points[ip])
        e: Entry | None = fixed.pop("_entry", None)
        scn = e.scenario if e else fixed.pop("scenario", c.scenario)
        data = datas.setdefault(scn, base_data(scn))
        rng = np.random.default_rng([c.seed, j if c.paired else i])
        options = dict(e.options) if e else {}
        for k in [k for k in fixed if k.startswith("options.")]:
            options[k[len("options."):]] = fixed.pop(k)
        params = dict(fixed)
        for k, d in c.random.items():
            params[k] = _draw(rng, d, _lookup(data, parse_key(k)))
        seed = int(rng.integers(0, 2**31 - 1))
        if c.noise_seed == "per_run":
            params["plant.seed"] = seed
        name = None if e is None else (e.name if per_entry == 1 else f"{e.name}.r{i:04d}")
        labels = dict(c.labels, **(e.labels if e else {}))
        out.append(RunSpec(i, scn, params, seed, name, labels, e.description if e else None, c.duration_s,
                           e.name if e else None, tuple(e.set) if e else (), options, c.mode))
    return out


def variant(result: dict) -> str:
    """What a campaign's tables group a run by: its [[run]] entry's name (one of a run list's
    variants, e.g. a scenario with the governor on), else its base scenario (a grid's)."""
    return (result.get("run") or {}).get("entry") or result["scenario"]


def resolved_scenario(run: RunSpec, campaign: Campaign) -> dict:
    """The run's scenario as one standalone TOML-shaped dict: the base scenario merged, the
    run's parameters set, the name made the run's, the description the run's (a named run that
    sets nothing keeps its scenario's), the campaign's duration."""
    data = copy.deepcopy(base_data(run.scenario))
    for k, v in run.params.items():
        _set(data, parse_key(k), v)
    data["scenario"]["name"] = run.run_id.replace(".", "_") if run.name else f"{campaign.name}_{run.run_id}"
    if run.description or run.params or not run.name:
        data["scenario"]["description"] = run.description or (
            f"campaign {campaign.name} run {run.index}: {run.scenario} with "
            + (", ".join(f"{k} = {v}" for k, v in run.params.items()) or "no changes"))
    if campaign.duration_s is not None:
        data["scenario"]["duration_s"] = campaign.duration_s
    return data


def run_by_name(c: Campaign, name: str) -> RunSpec:
    """The run of campaign ``c`` named ``name``; CampaignError naming the campaign and its runs
    when it has none of that name."""
    runs = {r.run_id: r for r in expand(c)}
    if name not in runs:
        raise CampaignError(f"{_display(c.path)}: no run {name!r} (runs: {', '.join(runs)})")
    return runs[name]


def write_run_scenario(campaign, run, path: Path) -> Path:
    """The standalone scenario file of one run of a campaign (a file, a name, or a Campaign; the
    run by its name or as a RunSpec of it): what the campaign runner writes for it, for a run of
    its own (a test, a replay). CampaignError naming the campaign when it has no run of that name."""
    import tomli_w

    c = campaign if isinstance(campaign, Campaign) else load(campaign)
    r = run if isinstance(run, RunSpec) else run_by_name(c, run)
    path = Path(path)
    path.write_text(tomli_w.dumps(resolved_scenario(r, c)))
    return path
