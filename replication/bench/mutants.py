"""The mutation panel of certification: hand-written faults in the result modules, and which
behavioural fingerprints (replication.fingerprint) each one changes.

``python -m replication.bench mutants run [--only ID ...]`` copies the package once per mutant,
applies the mutant (one exact text replacement, which must occur once), computes every fingerprint
with the copy in a process of its own, and compares them with the unmutated code's, computed the
same way first (and checked against this platform's record where it has one). It writes
``data/mutants.json`` (which carries its own sha256 and the command that makes it). ``... mutants
table`` writes ``results/tables/mutants.md`` from that file, after checking its digest.

A mutant is *caught* when a fingerprint changes, its recipes fail, or the resumed main recipe
stops equalling the uninterrupted one. "Before" counts only the recipes certification had until
2026-12-21 (``OLD_FAMILIES``); "after" counts them all. A mutant that no recipe can catch must be
listed in ``EQUIVALENT`` with the reason it cannot change any published byte; the panel's tests
hold every other mutant to being caught.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from datetime import date
from pathlib import Path

from replication.provenance import PACKAGE_DIR, REPO_DIR

PANEL_PATH = "data/mutants.json"
TABLE = "tables/mutants.md"
OLD_FAMILIES = ("main", "main-blocks", "main-test-extras", "control", "sweep-nd0", "deceivers-without-reward",
                "target-contact-defender", "defenders-near-targets")

# id -> (module, old text, new text, what it breaks)
MUTANTS: dict[str, tuple[str, str, str, str]] = {
    # --- replay buffer ---
    "buffer-capacity": ("buffer.py", "self.n_full = min(self.n_full, self.n_rows - e)",
                        "self.n_full = min(self.n_full, self.n_rows - e - 1)", "one row fewer kept once full (FP04)"),
    "buffer-start": ("buffer.py", "self.start = (self.start + self.n_cur) % self.n_rows",
                     "self.start = (self.start + self.n_cur + 1) % self.n_rows", "new episodes skip a row"),
    "buffer-len": ("buffer.py", "return self.n_full * self.T + self.n_cur * self.steps", "return self.n_full * self.T",
                   "current episodes never sampled"),
    "buffer-next-obs": ("buffer.py", "next_obs = np.take(obs_flat, i_obs + 1, axis=0)", "next_obs = np.take(obs_flat, i_obs, axis=0)",
                        "next observation = this one"),
    "buffer-own-reward": ("buffer.py", "i_tr.reshape(n_agents, batch_size), np.arange(n_agents)[:, None]]",
                          "i_tr.reshape(n_agents, batch_size), np.zeros(n_agents, dtype=np.int64)[:, None]]",
                          "every agent learns agent 0's reward"),
    "buffer-done": ("buffer.py", "self.done[rows, t] = done", "self.done[rows, t] = 1.0", "every step stored as terminal"),
    "buffer-row-order": ("buffer.py", "row = (self.start - self.n_full + row_in_seq) % self.n_rows",
                         "row = (self.start + row_in_seq) % self.n_rows", "complete rows indexed from the wrong end"),
    "buffer-high-water": ("buffer.py", "self.high_water = self.n_rows if end >= self.n_rows else max(self.high_water, end)",
                          "self.high_water = max(self.high_water, end)", "rows-written mark not capped at capacity"),
    # --- MADDPG update ---
    "maddpg-gamma": ("maddpg.py", "y = batch.rew + cfg.gamma * (1.0 - batch.done) * q_next",
                     "y = batch.rew + cfg.gamma * cfg.gamma * (1.0 - batch.done) * q_next", "discount gamma squared"),
    "maddpg-tau-actor": ("maddpg.py", "torch._foreach_lerp_(self.target_actor, self.actor, cfg.tau)",
                         "torch._foreach_lerp_(self.target_actor, self.actor, 2 * cfg.tau)", "target actors soft-updated twice as fast"),
    "maddpg-no-target-critic": ("maddpg.py", "torch._foreach_lerp_(self.target_critic, self.critic, cfg.tau)", "pass",
                                "target critics never updated"),
    "maddpg-critic-grad": ("maddpg.py", "dq = (q - y).mul_(2.0 / b)", "dq = (q - y).mul_(1.0 / b)", "critic gradient halved"),
    "maddpg-actor-reg": ("maddpg.py", "dlogits.add_(logits, alpha=2.0 * cfg.actor_reg / (b * a))",
                         "dlogits.add_(logits, alpha=0.0)", "actor regulariser's gradient dropped"),
    "maddpg-padded-rows": ("maddpg.py", "grads[0].mul_(self._critic_rows)", "pass",
                           "padded critic input rows not masked"),
    "maddpg-own-action": ("maddpg.py", "torch.diagonal(act_pi, 0, 0, 2).copy_(a_new.permute(1, 2, 0))", "pass",
                          "policy gradient at the buffer's action"),
    "maddpg-gumbel-sign": ("maddpg.py", "return torch.log(torch.log(u).neg_()).neg_()", "return torch.log(torch.log(u).neg_())",
                           "Gumbel noise of the wrong sign"),
    "maddpg-softmax-shift": ("maddpg.py", "e = (z - z.amax(dim=-1, keepdim=True)).exp_()", "e = z.exp()",
                             "softmax without its max shift (same value in exact arithmetic)"),
    "maddpg-adam-step": ("maddpg.py", "self.adam_step += 1", "self.adam_step += 2", "Adam's bias correction counts double"),
    "maddpg-online-target-actor": ("maddpg.py", "actor_forward(self.target_actor, next_own, self._ws, \"target_actor.\")",
                                   "actor_forward(self.actor, next_own, self._ws, \"target_actor.\")",
                                   "Bellman target with the online actors"),
    # --- rewards and counts ---
    "reward-defender-distance": ("env/rewards.py", "c.a * d_dt.min(axis=2)", "c.a * d_dt.max(axis=2)",
                                 "defenders shaped by the farthest attacking agent"),
    "reward-defender-contact": ("env/rewards.py", "(c.c * n_contacts)[:, None]", "c.c * contact_dt.sum(axis=2)",
                                "defender contact reward per defender, not per team"),
    "reward-contact-closed": ("env/rewards.py", "contact_dt = d_dt < c.defender_size + c.attacker_size",
                              "contact_dt = d_dt <= c.defender_size + c.attacker_size", "contact at exactly the radius sum"),
    "reward-sync-std": ("env/rewards.py", "nearest_target.std(axis=1)", "nearest_target.std(axis=1, ddof=1)",
                        "sample std in place of population std"),
    "reward-no-interception": ("env/rewards.py", "c.c_dprime * contact_dt[:, :, :nA].sum(axis=1)",
                               "0 * c.c_dprime * contact_dt[:, :, :nA].sum(axis=1)", "attackers not penalised when caught"),
    "reward-attacker-defender-sign": ("env/rewards.py", "c.b_dprime * d_dt[:, :, :nA].min(axis=1)",
                                      "-c.b_dprime * d_dt[:, :, :nA].min(axis=1)", "b'' with the wrong sign"),
    "reward-gauss-abs": ("env/rewards.py", "np.exp(-c.alpha1 * np.square(d_dd - c.f1))", "np.exp(-c.alpha1 * np.abs(d_dd - c.f1))",
                         "deceivers' bump of the wrong shape"),
    "reward-deceiver-attacker-max": ("env/rewards.py", "dist[:, D + nA : N, D : D + nA].min(axis=2)",
                                     "dist[:, D + nA : N, D : D + nA].max(axis=2)", "deceivers shaped by the farthest attacker"),
    "reward-boundary-signed": ("env/rewards.py", "bound(np.abs(team))", "bound(team)", "boundary only on the positive side"),
    "reward-bound-slope": ("env/rewards.py", "(x - 0.9) * 10", "(x - 0.9) * 5", "boundary ramp half as steep"),
    "count-ta": ("env/rewards.py", "\"Ta\": contact_dt[:, :, :nA].sum(axis=(1, 2)),", "\"Ta\": contact_dt[:, :, nA:].sum(axis=(1, 2)),",
                 "Ta counts deceiver contacts"),
    "count-lured": ("env/rewards.py", "d_dt.argmin(axis=2) >= nA", "d_dt.argmin(axis=2) > nA", "the first deceiver never lures"),
    "reward-target-radius": ("env/rewards.py", "else c.defender_size) + c.target_size", "else c.defender_size) + 2 * c.target_size",
                             "target contact radius grown"),
    "reward-evade-mean": ("env/rewards.py", "c.b_evade * d_dd.min(axis=1)", "c.b_evade * d_dd.mean(axis=1)",
                          "evading deceivers shaped by the mean defender"),
    "reward-none-has-contact": ("env/rewards.py", "if c.deceiver_reward != \"none\":", "if True:",
                                "reward-less deceivers still penalised for contact"),
    # --- physics, observations, scene options ---
    "world-damping": ("env/world.py", "vel = s.agent_vel * (1 - c.damping) + force * c.dt",
                      "vel = s.agent_vel * (1 - 2 * c.damping) + force * c.dt", "damping doubled"),
    "world-speed-limit": ("env/world.py", "over = speed > self.max_speed[None, :]", "over = speed > 2 * self.max_speed[None, :]",
                          "speed limits doubled"),
    "world-contact-sign": ("env/world.py", "w = -c.contact_force * pen / dist", "w = c.contact_force * pen / dist",
                           "contact forces attract"),
    "world-commander-blind": ("env/world.py", "return vis | self.is_commander[None, :, None]", "return vis",
                              "the commander blinded by forests"),
    "world-forest-radius": ("env/world.py", "return geom.dist[:, :, self._forest_cols] < self._forest_touch",
                            "return geom.dist[:, :, self._forest_cols] < 0.5 * self._forest_touch", "forests half as wide"),
    "world-forest-flag": ("env/world.py", "np.where(inf, 1.0, -1.0).reshape(E, -1),", "np.where(inf, 1.0, 0.0).reshape(E, -1),",
                          "in-forest flag 0 in place of -1"),
    "world-spawn": ("env/world.py", "ap = gen.uniform(-c.agent_spawn, c.agent_spawn, size=(n, self.n_agents, 2))",
                    "ap = gen.uniform(-c.agent_spawn, 0.9 * c.agent_spawn, size=(n, self.n_agents, 2))", "agents spawn off-centre"),
    "world-near-targets": ("env/world.py", "k = self.sl_target.start + np.arange(self.n_def) % c.n_targets",
                           "k = self.sl_target.start + 0 * np.arange(self.n_def)", "every defender starts at the first target"),
    "world-hidden-order": ("env/world.py", "order = np.argsort(key, axis=-1, kind=\"stable\")",
                           "order = np.argsort(-key, axis=-1, kind=\"stable\")", "hidden roles sorted farthest first"),
    "world-still-one-moves": ("env/world.py", "u[:, self.n_def + self.n_att:] = 0.0", "u[:, self.n_def + self.n_att + 1:] = 0.0",
                              "one 'still' deceiver moves"),
    "world-action-axes": ("env/world.py", "return np.stack([a[..., 1] - a[..., 2], a[..., 3] - a[..., 4]], axis=-1)",
                          "return np.stack([a[..., 2] - a[..., 1], a[..., 3] - a[..., 4]], axis=-1)", "x command reversed"),
    # --- logs, statistics, files ---
    "log-precision": ("metrics.py", "else \"{:.6g}\")", "else \"{:.5g}\")", "log floats with 5 digits"),
    "log-first-reach": ("metrics.py", "(np.asarray(info[\"Tr\"]) > 0)] = self.steps",
                        "(np.asarray(info[\"Tr\"]) > 0)] = self.steps + 1", "first reach one step late"),
    "stats-lured": ("metrics.py", "out[\"lured\"] = float(log[\"lured\"].mean())", "out[\"lured\"] = float(log[\"lured\"].median())",
                    "test statistic lured as a median"),
    "blocks-sum-all": ("metrics.py", "(grouped[c].sum() if c in counts else grouped[c].mean())", "grouped[c].sum()",
                       "compact log sums averages"),
    "gzip-level": ("metrics.py", "mtime=0, compresslevel=9", "mtime=0, compresslevel=6", "gzip level 6"),
    "json-indent": ("runconfig.py", "json.dumps(obj, indent=2, sort_keys=True)", "json.dumps(obj, indent=1, sort_keys=True)",
                    "JSON files indented by 1"),
    "policy-metadata-order": ("policy.py", "meta = {\"policy\": json.dumps(info, sort_keys=True)}",
                              "meta = {\"policy\": json.dumps(info)}", "policy metadata keys unsorted"),
    # --- learner schedule, resume, test phase ---
    "learner-update-count": ("learner.py", "for _ in range(self.transitions // m.update_every - before // m.update_every):",
                             "for _ in range(max(0, self.transitions // m.update_every - before // m.update_every - 1)):",
                             "one update round fewer per crossing"),
    "learner-learning-starts": ("learner.py", "if len(self.buffer) >= m.learning_starts:", "if len(self.buffer) > 2 * m.learning_starts:",
                                "learning starts late"),
    "learner-no-exploration": ("learner.py", "explore=True, noise_gen=self.noise_gen", "explore=False, noise_gen=self.noise_gen",
                               "no exploration noise"),
    "resume-replay-rng": ("learner.py", "self.replay_rng.bit_generator.state = scalars[\"replay_rng\"]", "pass",
                          "resume forgets the replay stream's state"),
    "resume-transitions": ("learner.py", "scalars[\"episode\"], scalars[\"transitions\"], scalars[\"updates\"]",
                           "scalars[\"episode\"], 0, scalars[\"updates\"]", "resume resets the transition count"),
    "test-trajectory-seed": ("rollout.py", "np.random.SeedSequence([cfg.seed, 7, episode_seed])",
                             "np.random.SeedSequence([cfg.seed, 8, episode_seed])", "recorded episode from another stream (FP05)"),
    "test-batch-size": ("rollout.py", "n_worlds: int = 100,", "n_worlds: int = 50,", "test episodes in batches of 50"),
}

EQUIVALENT = {
    "buffer-high-water": "high_water only bounds the rows a checkpoint saves; past capacity it exceeds n_rows and the "
                         "slice [0, high_water) still saves every row, so no byte of any file changes",
    "maddpg-padded-rows": "a padded input entry of the critic is always exactly zero, so the weight gradient of its "
                          "row is a sum of zeros with or without the mask, and Adam moves a weight whose gradient has "
                          "always been zero by exactly zero",
    "reward-contact-closed": "d = l + l' exactly has probability zero for positions drawn from continuous distributions; "
                             "no recipe step puts two discs exactly at their radius sum",
}


def apply(src_root: Path, mutant: str) -> None:
    """Apply ``mutant`` to the package copy under ``src_root`` (ValueError unless its text occurs once)."""
    module, old, new, _ = MUTANTS[mutant]
    path = src_root / "replication" / module
    text = path.read_text()
    if text.count(old) != 1:
        raise ValueError(f"mutant {mutant}: its text occurs {text.count(old)} times in {module}, not once")
    path.write_text(text.replace(old, new))


def _copy(root: Path) -> None:
    shutil.copytree(PACKAGE_DIR, root / "replication", ignore=shutil.ignore_patterns("__pycache__"))
    (root / "paper").symlink_to(REPO_DIR / "paper")


def fingerprints_of(root: Path) -> dict | str:
    """The fingerprints of the package copy under ``root`` (a process of its own), or why it failed."""
    env = {**os.environ, "PYTHONPATH": str(root), "OMP_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    res = subprocess.run([sys.executable, "-c", "import json; from replication.fingerprint import fingerprints; "
                          "print(json.dumps(fingerprints()))"], cwd=root, env=env, capture_output=True, text=True, timeout=1800)
    if res.returncode != 0:
        return (res.stderr.strip().splitlines() or ["failed"])[-1][:200]
    return json.loads(res.stdout.strip().splitlines()[-1])


def verdict_of(base: dict, fps: dict | str) -> dict:
    """Which fingerprints a mutant changed; caught before (old recipes) and after (all)."""
    from replication.fingerprint import RESUMED_KEY

    if isinstance(fps, str):
        return {"changed": [], "error": fps, "caught_before": True, "caught_after": True}
    changed = sorted(f for f in base if fps.get(f) != base[f])
    resume_broken = fps.get(RESUMED_KEY) != fps.get("main")
    return {"changed": changed, "resume_differs": resume_broken,
            "caught_before": any(f in OLD_FAMILIES for f in changed),
            "caught_after": bool(changed) or resume_broken}


def run_panel(only: list[str] | None = None, out: Path | None = None) -> dict:
    from tqdm import tqdm

    from replication.fingerprint import RECIPES, recipe_set_id
    from replication.numerics import platform_id
    from replication.provenance import certificates, code_version

    ids = only or list(MUTANTS)
    unknown = sorted(set(ids) - set(MUTANTS))
    if unknown:
        raise SystemExit(f"mutants: unknown mutant(s) {', '.join(unknown)}; known: {', '.join(MUTANTS)}")
    with tempfile.TemporaryDirectory() as tmp:
        base_root = Path(tmp) / "base"
        _copy(base_root)
        base = fingerprints_of(base_root)
        if isinstance(base, str):
            raise SystemExit(f"mutants: the unmutated code's recipes failed: {base}")
        record = certificates().get("platforms", {}).get(platform_id(), {}).get("fingerprints", {})
        if any(record.get(f, base[f]) != base[f] for f in base):
            raise SystemExit("mutants: the unmutated code does not give this platform's recorded fingerprints; certify first")
        rows = {}
        for mutant in tqdm(ids, desc="mutants", unit="mutant"):
            root = Path(tmp) / mutant
            _copy(root)
            apply(root, mutant)
            rows[mutant] = verdict_of(base, fingerprints_of(root))
            shutil.rmtree(root)
    panel = {"platform": platform_id(), "code_version": code_version(), "recipes": sorted(RECIPES),
             "recipe_set": recipe_set_id(), "old_families": list(OLD_FAMILIES), "date": date.today().isoformat(),
             "command": "python -m replication.bench mutants run" + (f" --only {' '.join(ids)}" if only else ""),
             "mutants": rows}
    if out is not None:
        write_panel(Path(out), panel)
    return panel


PANEL_COMMAND = "python -m replication.bench mutants run"


def write_panel(path: Path, panel: dict) -> None:
    """Write the panel, sealed with its sha256; mutants run before with the same code, platform and
    recipes are kept."""
    from replication.provenance import write_sealed

    if path.exists():
        old = read_panel(path)
        same = ("code_version", "platform", "recipe_set")
        if all(old.get(k) == panel[k] for k in same):
            panel = {**old, "mutants": {**old["mutants"], **panel["mutants"]}, "date": panel["date"], "command": PANEL_COMMAND}
    write_sealed(path, panel)


def read_panel(path: Path) -> dict:
    """The panel file, after checking its sha256 (ValueError otherwise)."""
    from replication.provenance import read_sealed

    return read_sealed(path, PANEL_COMMAND)


def panel_table(panel: dict) -> str:
    """The panel as markdown: shares caught before and after, then one row per mutant."""
    rows = panel["mutants"]
    n = len(rows)
    before = sum(r["caught_before"] for r in rows.values())
    after = sum(r["caught_after"] for r in rows.values())
    survivors = [m for m, r in rows.items() if not r["caught_after"]]
    out = ["# Mutation panel of certification", "",
           f"{n} hand-written mutants of the result modules (replication.bench.mutants), each run through every "
           f"fingerprint recipe on platform `{panel['platform']}` (code version {panel['code_version'][:12]}, "
           f"{panel['date']}). A mutant is caught when a fingerprint changes, a recipe fails, or the resumed recipe "
           "stops equalling the uninterrupted one.", "",
           f"- caught by the recipes before 2026-12-21 ({', '.join(panel['old_families'])}): **{before} of {n}** "
           f"({before / n:.0%})",
           f"- caught by all recipes now ({', '.join(panel['recipes'])}, and the resume check): **{after} of {n}** "
           f"({after / n:.0%})",
           f"- not caught: {len(survivors)}, each shown equivalent below" if survivors else "- not caught: none", "",
           "| mutant | module | what it breaks | caught before | caught now | by |", "|---|---|---|---|---|---|"]
    for m, r in rows.items():
        module, _, _, what = MUTANTS.get(m, ("?", "", "", "?"))
        by = r.get("error") and f"recipes fail: {r['error'][:60]}" or ", ".join(r["changed"]) or (
            "resume check" if r.get("resume_differs") else "—")
        out.append(f"| {m} | {module} | {what} | {'yes' if r['caught_before'] else 'no'} | "
                   f"{'yes' if r['caught_after'] else 'no'} | {by} |")
    if survivors:
        out += ["", "Why each mutant that no recipe catches is equivalent (it changes no published byte):", ""]
        out += [f"- **{m}**: {EQUIVALENT.get(m, 'NOT EXPLAINED')}" for m in survivors]
    return "\n".join(out) + "\n"


def write_table(data, results: Path) -> Path | None:
    """Write results/tables/mutants.md from the sealed panel in ``data`` (a data folder or a
    replication.dataview.DataView); None where there is no panel."""
    from replication.dataview import view_of
    from replication.provenance import atomic_write_bytes

    panel = view_of(data).sealed(Path(PANEL_PATH).name, PANEL_COMMAND)
    if panel is None:
        return None
    dest = Path(results) / TABLE
    dest.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(dest, panel_table(panel).encode())
    return dest


def mutation_section(data_dir, results: Path) -> list[str]:
    """REPORT.md's section on certification's mutation panel (the table ``write_table`` writes), or
    a line saying that data/ holds no panel yet."""
    out = ["## What certification can see", "",
           "`python -m replication certify` accepts changed code only if every behavioural fingerprint (short "
           "canonical trainings: `replication.fingerprint`) is unchanged. The mutation panel "
           "(`python -m replication.bench mutants run`) measures what that can see: faults written into the result "
           "modules, one at a time.", ""]
    dest = write_table(data_dir, results)
    if dest is None:
        return out + ["data/ holds no mutation panel yet.", ""]
    lines = dest.read_text().splitlines()
    return out + [f"##{lines[0]}", *lines[1:], ""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m replication.bench mutants", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    run = sub.add_parser("run", help="run the panel (or --only some mutants) and write data/mutants.json")
    run.add_argument("--only", nargs="+", metavar="ID")
    sub.add_parser("table", help="write results/tables/mutants.md from data/mutants.json")
    sub.add_parser("list", help="list the mutants")
    args = ap.parse_args(argv)
    if args.what == "list":
        for m, (module, _, _, what) in MUTANTS.items():
            print(f"{m:32s} {module:16s} {what}")
        return 0
    if args.what == "run":
        panel = run_panel(args.only, REPO_DIR / PANEL_PATH)
        print(panel_table(panel))
        return 0
    dest = write_table(REPO_DIR / "data", REPO_DIR / "results")
    print(dest or f"no {PANEL_PATH}; run `python -m replication.bench mutants run` first")
    return 0 if dest else 1
