"""The experiment registry: the one list of runs. Every plan, figure, report and test is derived
from it.

An ``Experiment`` is a named setting (scene overrides, episodes); a ``Run`` is an experiment at a
seed, published in data/<run id>/. A run is fully described by (experiment, seed, episodes,
overrides); ``--set key=value`` overrides any field of the scene, algorithm or run settings by name
(replication.runconfig; the names do not overlap).

Families:
| family | experiments | seeds | paper |
|---|---|---|---|
| paper | main, control, long, sweep-nd0 ... sweep-nd4 | 0 | Figs 2-15, Tables 1-2 (sweep-nd3 is main) |
| pilot | main and control at 20,000 episodes | 1000 | none (paper/pilot.md) |
| sensitivity | screen-pXX-nd{0,3}, full-pXX-nd{0,3}, ablate-pXX-{none,evade} | see studies/sensitivity/design.py | paper/sensitivity.md |
| recon | recon-{main,control,long,sweep-nd{0,1,2,4}} at the selected constants | 0-4 (long 0-2) | paper/selected-constants.json |
| mechanism | sweep-pXX-nd{1,2,4} at the step-1 points (with full-pXX-nd{0,3} and ablate-p14-none) | 0-1 | paper/mechanism.md |
| ensemble | ensemble-{main,control,sweep-nd0}, ensemble-p14-{main,sweep-nd0} (10,000 ep.) | 100-115, 200-215 | none |
| headroom | headroom-{p03,p17}-ndK, headroom-p03-{none,still,evade}, headroom-p03-hidden-nd{0,3} | 0-4 | paper/headroom.md |

The ensemble family holds the references of the quick reproduction check (amendment of 2026-12-21
in paper/aggregation.md): seeds 100-115 made with the native kernels, 200-215 with AVX2 kernels.

Where two experiments differ only in their names, a run of one may be published as the other's
(``Experiment.shared``, checked at import): the recon family's main and sweep-nd0 at seeds 0-1 are
the sensitivity study's full-length runs at the selected point; the study's full-length runs at
p12 are the paper family's main and sweep-nd0 (``ARCHIVE_RUNS``), and its evade ablations at p12
and at the selected point are control and recon-control.

A long run trains its 121,000 episodes from the start. Its first 81,000 episodes are the main run's
at the same seed, row for row (results/REPORT.md, "Runs that trained the same episodes"), so it could start from the main
run's final training state; it does not, because that state (replay buffer included) would have to
outlive the main run's work folder and travel between cluster workers, and long would have to wait
for main, for a saving of about 8% of the recon plan's compute.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from replication.env.config import ConfigError, make_config
from replication.maddpg import MADDPGConfig
from replication.paper import PAPER_EPISODES
from replication.runconfig import GROUPS, RunConfig, RunSettings, field_owners, make_maddpg, parse_value
from replication.studies.headroom import design as headroom
from replication.studies.mechanism import design as mechanism
from replication.studies.sensitivity import design as sensitivity

__all__ = ["EXPERIMENTS", "Experiment", "PLANS", "Run", "RunConfig", "RunSettings", "overrides_of", "plan", "reproduce_line",
           "resolve"]


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    episodes: int
    scenario: dict = field(default_factory=dict)
    paper: str = ""
    """Where the paper shows this setting."""
    same_as: str | None = None
    """Another experiment this one is identical to (sweep-nd3 is the main run); never run itself."""
    family: str = "paper"
    seeds: tuple[int, ...] = (0,)
    """Seeds the family's plan runs this experiment at."""
    log: str = "full"
    """How the published run keeps its training log: "full" (episodes.csv.gz) or "blocks"
    (blocks.csv.gz, 100-episode summaries; replication.rundir)."""
    shared: tuple[tuple[int, str], ...] = ()
    """(seed, experiment) pairs: at that seed this experiment's run is published as that
    experiment's run, which has every setting of this one but the name (checked at import), so it
    trains the same episodes and is not made twice (``Run.folder``)."""

    @property
    def n_deceivers(self) -> int:
        return make_config(**self.scenario).n_deceivers

    def runs(self) -> list["Run"]:
        return [Run(self.name, s) for s in self.seeds]


@dataclass(frozen=True)
class Run:
    """One experiment at one seed (and, for the pilot, a shorter length)."""

    experiment: str
    seed: int
    episodes: int | None = None

    @property
    def exp(self) -> Experiment:
        return EXPERIMENTS[self.experiment]

    @property
    def id(self) -> str:
        """The run's folder under data/: the experiment's name for the paper family's seed-0 runs,
        else <family>/<experiment>-s<seed> (pilot: pilot-<experiment>-s<seed>-<k>k)."""
        e = self.exp
        if self.episodes is not None:
            return f"pilot-{e.name}-s{self.seed}-{self.episodes // 1000}k"
        if e.family == "paper" and self.seed == 0:
            return e.name
        return f"{e.family}/{e.name}-s{self.seed}"

    @property
    def published_as(self) -> str:
        """The experiment whose run at this seed holds this run's outputs: this one, or another
        that trains the same episodes (``Experiment.shared``)."""
        other = dict(self.exp.shared).get(self.seed) if self.episodes is None else None
        return other or self.experiment

    @property
    def folder(self) -> str:
        """Where the run's outputs are published under data/: its own ``id``, or that of the run it
        is published as."""
        other = self.published_as
        return self.id if other == self.experiment else Run(other, self.seed).id

    @property
    def n_episodes(self) -> int:
        return self.episodes or self.exp.episodes

    def config(self, overrides: dict[str, Any] | None = None, episodes: int | None = None) -> RunConfig:
        return resolve(self.experiment, self.seed, episodes or self.episodes, overrides)

    def cost(self) -> float:
        """Relative compute: episodes x agents^2 (an update's work grows with the square)."""
        return self.n_episodes * make_config(**self.exp.scenario).n_agents ** 2


def _paper() -> list[Experiment]:
    return [
        Experiment("main", "N_d = 3 deceivers with the deception reward (eq. 7)", PAPER_EPISODES["main"], {},
                   "Figs 2-6; Tables 1-2, N_d = 3"),
        Experiment("control", "N_d = 3 deceivers that only evade (controlled experiment)", PAPER_EPISODES["control"],
                   {"deceiver_reward": "evade"}, "Figs 7-11"),
        Experiment("long", "the main setting trained for 121,000 episodes", PAPER_EPISODES["long"], {}, "Figs 12-15"),
        *[
            Experiment(f"sweep-nd{k}", f"N_d = {k} deceivers with the deception reward", PAPER_EPISODES[f"sweep-nd{k}"],
                       {"n_deceivers": k}, f"Tables 1-2, N_d = {k}", same_as="main" if k == 3 else None)
            for k in range(5)
        ],
    ]


ARCHIVE_RUNS = {3: "main", 0: "sweep-nd0"}
"""The paper family's experiments at the archive's constants with N_d = 3 and 0: the sensitivity
study's reference point p12, and the runs that test the seed-0 verdicts at other seeds."""


def _sensitivity_shared(name: str) -> tuple[tuple[int, str], ...]:
    """The study's runs that data/ holds under another experiment's name (paper/sensitivity.md,
    amendments of 2026-12-15 and 2026-12-16): at p12, the full-length runs are the paper family's
    main and sweep-nd0 at every seed, and the evade ablation is control; at the selected point (if
    the ablation was extended to it), the evade ablation is recon-control."""
    nd = {sensitivity.full_name(sensitivity.ARCHIVE_POINT, k): k for k in ARCHIVE_RUNS}.get(name)
    if nd is not None:
        return tuple((s, ARCHIVE_RUNS[nd]) for s in sensitivity.FULL_SEEDS)
    if name == sensitivity.ablation_name(sensitivity.ARCHIVE_POINT, "evade"):
        return ((0, "control"),)
    extra = sensitivity.selected_ablation_point()
    if extra and name == sensitivity.ablation_name(extra, "evade"):
        return ((0, "recon-control"),)
    return ()


def _sensitivity() -> list[Experiment]:
    out = []
    for p in sensitivity.POINTS:
        for nd in (0, 3):
            out.append(Experiment(sensitivity.screen_name(p.id, nd), f"screen, {p.label}, N_d = {nd}", sensitivity.SCREEN_EPISODES,
                                  {**p.scenario, "n_deceivers": nd}, "paper/sensitivity.md, stage 1",
                                  family="sensitivity", seeds=sensitivity.SCREEN_SEEDS, log="blocks"))
        for nd in (0, 3):
            out.append(Experiment(sensitivity.full_name(p.id, nd), f"full length, {p.label}, N_d = {nd}", sensitivity.FULL_EPISODES,
                                  {**p.scenario, "n_deceivers": nd}, "paper/sensitivity.md, stage 2",
                                  family="sensitivity", seeds=sensitivity.FULL_SEEDS, log="blocks",
                                  shared=_sensitivity_shared(sensitivity.full_name(p.id, nd))))
        for reward in ("none", "evade"):
            out.append(Experiment(sensitivity.ablation_name(p.id, reward), f"ablation, {p.label}, N_d = 3, deceiver reward {reward}",
                                  sensitivity.FULL_EPISODES, {**p.scenario, "n_deceivers": 3, "deceiver_reward": reward},
                                  "paper/sensitivity.md, ablation", family="sensitivity", seeds=sensitivity.ABLATION_SEEDS, log="blocks",
                                  shared=_sensitivity_shared(sensitivity.ablation_name(p.id, reward))))
    return out


RECON_SEEDS = (0, 1, 2, 3, 4)
RECON_LONG_SEEDS = (0, 1, 2)


def _recon_shared(name: str, point: str | None) -> tuple[tuple[int, str], ...]:
    """The runs of the paper's experiment ``name`` at the selected ``point`` that data/ already
    holds under another name (paper/aggregation.md, amendment of 2026-12-16): at a stage-2 point,
    main and sweep-nd0 at the study's full-length seeds are its full-length runs at N_d = 3 and 0;
    at the archive's constants (p12, or no point), every run the paper family holds."""
    if point in (None, "", sensitivity.ARCHIVE_POINT):
        seeds = (0, 1, 2) if name in ARCHIVE_RUNS.values() else (0,)
        return tuple((s, name) for s in seeds)
    nd = {v: k for k, v in ARCHIVE_RUNS.items()}.get(name)
    return () if nd is None else tuple((s, sensitivity.full_name(point, nd)) for s in sensitivity.FULL_SEEDS)


def _recon(chosen: dict) -> list[Experiment]:
    """The paper's experiments at the constants the sensitivity study selected (issue of the seeds
    study): recon-<name>, seeds 0-4 (long: 0-2). Empty until paper/selected-constants.json exists;
    if the study selected no point, the constants are the archive's (an empty scene override)."""
    if not chosen:
        return []
    scene = dict(chosen.get("scenario") or {})
    where = f"constants selected by the sensitivity study ({chosen.get('point') or 'none: the archive'})"
    out = []
    for e in _paper():
        if e.same_as:
            continue
        seeds = RECON_LONG_SEEDS if e.name == "long" else RECON_SEEDS
        shared = tuple((s, x) for s, x in _recon_shared(e.name, chosen.get("point")) if s in seeds)
        out.append(Experiment(f"recon-{e.name}", f"{e.description}, at the {where}", e.episodes,
                              {**scene, **e.scenario}, e.paper, family="recon", seeds=seeds, log="blocks",
                              shared=shared))
    return out


def _mechanism() -> list[Experiment]:
    """Step 3 of paper/mechanism.md: the rest of the deceiver sweep at each step-1 point (planned
    only at the points paper/mechanism-step1.json names)."""
    return [Experiment(mechanism.sweep_name(pid, nd), f"sweep, {sensitivity.POINT[pid].label}, N_d = {nd}", sensitivity.FULL_EPISODES,
                       {**sensitivity.POINT[pid].scenario, "n_deceivers": nd}, "paper/mechanism.md, step 3",
                       family="mechanism", seeds=mechanism.SEEDS, log="blocks")
            for pid in mechanism.sweep_candidates() for nd in mechanism.SWEEP_NDS]


ENSEMBLE_EPISODES = 10_000
"""The quick length (replication.reproduce.QUICK_EPISODES): the reference ensembles' training length."""
ENSEMBLE_SEEDS = {"native": tuple(range(100, 116)), "avx2": tuple(range(200, 216))}
"""The ensembles' seeds by the numeric platform meant to make them (paper/aggregation.md, amendment
of 2026-12-21): the machine's native kernels, and ``ATEN_CPU_CAPABILITY=avx2 MKL_CBWR=AVX2``. The
platform a run was made on is the one its manifest records."""
ENSEMBLE_OF = {"main": "ensemble-main", "sweep-nd0": "ensemble-sweep-nd0", "control": "ensemble-control"}
"""The paper family's experiments with a reference ensemble at the archive's constants."""
ENSEMBLE_P14 = {"main": "ensemble-p14-main", "sweep-nd0": "ensemble-p14-sweep-nd0"}
"""Those at p14, the constants paper/selected-constants.json records."""


def _ensembles(chosen: dict) -> list[Experiment]:
    """The reference ensembles of the quick reproduction check: the paper's main, control and
    sweep-nd0 at the archive's constants, and main and sweep-nd0 at the selected constants (p14),
    each at the quick length, 16 seeds per platform."""
    seeds = tuple(s for group in ENSEMBLE_SEEDS.values() for s in group)
    paper = {e.name: e for e in _paper()}
    scene = dict(chosen.get("scenario") or {})
    out = [Experiment(name, f"{paper[base].description}, quick length (reference ensemble)", ENSEMBLE_EPISODES,
                      dict(paper[base].scenario), "paper/aggregation.md, amendment of 2026-12-21",
                      family="ensemble", seeds=seeds, log="blocks") for base, name in ENSEMBLE_OF.items()]
    if chosen.get("point"):
        out += [Experiment(name, f"{paper[base].description}, at {chosen['point']}, quick length (reference ensemble)",
                           ENSEMBLE_EPISODES, {**scene, **paper[base].scenario},
                           "paper/aggregation.md, amendment of 2026-12-21", family="ensemble", seeds=seeds, log="blocks")
                for base, name in ENSEMBLE_P14.items()]
    return out


def _headroom() -> list[Experiment]:
    """paper/headroom.md: the sweep at two points with room for Tr to rise, the arms and hidden roles at p03."""
    return [Experiment(name, what, sensitivity.FULL_EPISODES, scene, "paper/headroom.md", family="headroom", seeds=headroom.STUDY_SEEDS,
                       log="blocks", shared=shared) for name, what, scene, shared in headroom.experiments()]


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [*_paper(), *_sensitivity(), *_recon(sensitivity.read_chosen()), *_mechanism(),
                                                           *_ensembles(sensitivity.read_chosen()), *_headroom()]}


def _sensitivity_plan() -> list[Run]:
    """Stage 1 and the ablation at p12 always; stage 2 and the best point's ablation once
    paper/sensitivity-selection.json names the points; the ablation without deceiver reward at
    the selected point once paper/selected-constants.json names one. At p12 the full runs are the
    paper family's main and sweep-nd0 (seed 0 in data/main, data/sweep-nd0; other seeds in
    data/paper/), and its evade ablation is control."""
    # seed by seed, point by point: every finished pair of runs completes a point at one seed; p12's
    # ablation (one long run) after the first seed, so that it runs beside the second seed's screen
    screen = [[Run(sensitivity.screen_name(p.id, nd), s) for p in sensitivity.POINTS for nd in (3, 0)] for s in sensitivity.SCREEN_SEEDS]
    runs = [*screen[0], Run(sensitivity.ablation_name(sensitivity.ARCHIVE_POINT, "none"), 0), *[r for seed in screen[1:] for r in seed]]
    sel = sensitivity.read_selection()
    if sel.get("stage2"):
        paper = set(_paper_plan())
        for pid in [sensitivity.ARCHIVE_POINT, *sel["stage2"]]:
            for nd in (0, 3):
                for s in sensitivity.FULL_SEEDS:
                    r = Run(sensitivity.full_name(pid, nd), s)
                    r = Run(r.published_as, s)  # p12: the paper family's main and sweep-nd0
                    if r not in paper:
                        runs.append(r)
        best = sel["stage2"][0]
        runs += [Run(sensitivity.ablation_name(best, r), s) for r in ("none", "evade") for s in sensitivity.ABLATION_SEEDS]
    extra = sensitivity.selected_ablation_point()
    if extra:  # its evade arm is recon-control at seed 0 (the recon plan's run)
        runs += [Run(sensitivity.ablation_name(extra, "none"), s) for s in sensitivity.ABLATION_SEEDS]
    return runs


def _mechanism_plan() -> list[Run]:
    """paper/mechanism.md: step 4's no-reward ablation at p14, seeds 1-4; step 1, point by point
    (N_d = 3 then 0, seeds 0-1); step 3's sweeps at the points paper/mechanism-step1.json names."""
    runs = [Run(sensitivity.ablation_name(mechanism.ABLATION_POINT, "none"), s) for s in mechanism.NO_REWARD_SEEDS]
    runs += [Run(sensitivity.full_name(pid, nd), s) for pid in mechanism.step1_points() for nd in (3, 0) for s in mechanism.SEEDS]
    runs += [Run(mechanism.sweep_name(pid, nd), s) for pid in mechanism.read_step1().get("sweep_points", [])
             for nd in mechanism.SWEEP_NDS for s in mechanism.SEEDS]
    return runs


def _ensemble_plan(platform: str | None = None) -> list[Run]:
    """The reference ensembles, seed by seed: sweep-nd0 and main at p12 first (the runs the README's
    check names), then control, then the p14 pair. ``platform``: only the seeds meant for it."""
    groups = [ENSEMBLE_SEEDS[platform]] if platform else list(ENSEMBLE_SEEDS.values())
    order = [ENSEMBLE_OF["sweep-nd0"], ENSEMBLE_OF["main"], ENSEMBLE_OF["control"], *ENSEMBLE_P14.values()]
    names = [n for n in order if n in EXPERIMENTS]
    runs = []
    for i, name in enumerate(names):
        block = names[:2] if i == 0 else [] if i == 1 else [name]
        for s in zip(*groups):
            runs += [Run(n, seed) for seed in s for n in block]
    return runs


def plan(name: str) -> list[Run]:
    """The runs of a plan in the order they start (see PLANS)."""
    if name not in PLANS:
        raise ConfigError(f"unknown plan {name!r}; known: {', '.join(PLANS)}")
    return PLANS[name]()


def _paper_plan() -> list[Run]:
    """Most expensive first, so that parallel jobs finish close together."""
    runs = [r for e in EXPERIMENTS.values() if e.family == "paper" and not e.same_as for r in e.runs()]
    return sorted(runs, key=lambda r: -r.cost())


PLANS = {
    "paper": _paper_plan,
    "pilot": lambda: [Run("main", 1000, 20_000), Run("control", 1000, 20_000)],
    "archive-seeds": lambda: [Run(ARCHIVE_RUNS[nd], s) for s in (1, 2) for nd in (3, 0)],
    "recon": lambda: sorted((r for e in EXPERIMENTS.values() if e.family == "recon" for r in e.runs()
                             if r.folder == r.id), key=lambda r: (r.seed, -r.cost())),
    "sensitivity": _sensitivity_plan,
    "mechanism": _mechanism_plan,
    "ensemble": _ensemble_plan,
    "ensemble-native": lambda: _ensemble_plan("native"),
    "ensemble-avx2": lambda: _ensemble_plan("avx2"),
    "headroom": lambda: [r for r in (Run(n, s) for n, s in headroom.plan_order() if n in EXPERIMENTS) if r.folder == r.id],
}


def sweep_runs() -> dict[int, str]:
    """N_d -> the paper family's experiment with that many deceivers and the deception reward."""
    out = {}
    for e in EXPERIMENTS.values():
        if e.family == "paper" and e.name.startswith("sweep-nd"):
            out[e.n_deceivers] = e.same_as or e.name
    return out


def resolve(name: str, seed: int = 0, episodes: int | None = None, overrides: dict[str, Any] | None = None) -> RunConfig:
    """The full configuration of experiment ``name`` with ``overrides`` (field name -> value).

    Override values may be strings (as from the command line); they are parsed to the field's type.
    """
    if name not in EXPERIMENTS:
        raise ConfigError(f"unknown experiment {name!r}; see `python -m replication list`")
    exp = EXPERIMENTS[name]
    if episodes is not None and (isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1):
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    groups: dict[str, dict] = {"scenario": dict(exp.scenario), "maddpg": {}, "run": {}}
    defaults = {"scenario": make_config(**exp.scenario), "maddpg": MADDPGConfig(), "run": RunSettings()}
    owners = field_owners()
    for key, value in (overrides or {}).items():
        if key not in owners:
            raise ConfigError(f"unknown --set key {key!r}; allowed keys: {', '.join(sorted(owners))}")
        group = owners[key]
        if isinstance(value, str):
            value = parse_value(key, value, getattr(defaults[group], key))
        groups[group][key] = value
    try:
        run = RunSettings(**groups["run"])
    except TypeError as err:
        raise ConfigError(str(err)) from None
    assert set(groups) == set(GROUPS)
    return RunConfig(name, seed, int(episodes or exp.episodes), make_config(**groups["scenario"]),
                     make_maddpg(**groups["maddpg"]), run)


def overrides_of(cfg: RunConfig) -> dict[str, object]:
    """The fields of cfg that differ from its experiment's registry defaults."""
    base = resolve(cfg.experiment, cfg.seed, cfg.episodes).to_dict()
    now = cfg.to_dict()
    out = {}
    for group in ("scenario", "maddpg", "run"):
        for k, v in now[group].items():
            if base[group].get(k) != v:
                out[k] = v
    return out


def reproduce_line(cfg: RunConfig) -> str:
    """The command line that trains cfg's run again, as its manifest records it ("reproduce")."""
    return (f"python -m replication train {cfg.experiment} --seed {cfg.seed} --episodes {cfg.episodes}"
            + "".join(f" --set {k}={v}" for k, v in overrides_of(cfg).items()))


def _check_registry() -> None:
    for e in EXPERIMENTS.values():
        make_config(**e.scenario)  # every experiment's scene is valid
        if e.same_as and e.same_as not in EXPERIMENTS:
            raise AssertionError(f"{e.name}: same_as {e.same_as!r} is not an experiment")
        for seed, other in e.shared:  # a shared run must be the one this run would make
            mine, theirs = resolve(e.name, seed).to_dict(), resolve(other, seed).to_dict()
            if {**mine, "experiment": other} != theirs:
                raise AssertionError(f"{e.name} at seed {seed} is published as {other}, whose settings differ")


_check_registry()
