"""The physics floor, measured: per-step cost and trial outcomes of cheaper physics settings.

Runs the first trials of the two campaigns -- the paper-000 sweep (virtual thumb, configs/
paper000.toml, ``--positions`` positions of its sampled region) and the paper-001 gain
comparison (mbt, configs/paper001.toml through ``compare_gains_config``, ``--repeats`` seeds
of each gain) -- once per physics variant, each variant in its own process (worlds are cached
per process), and reports per variant: physics wall time per simulated second and per
``mj_step``, and how many trials end with another outcome than with the current settings
(and the mbt's convergence times next to the current ones).

    python bench/physics_floor.py [--positions 8] [--repeats 2] [--variants base,noslip1,...]

The defaults (SceneConfig: 2 ms steps, 3 noslip iterations, elliptic cones; Newton, tolerance
1e-8) are not changed here: a variant patches them inside its own process only.
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import subprocess
import sys
import time

VARIANTS: dict[str, dict] = {
    "base": {},
    "noslip2": {"scene": {"noslip_iterations": 2}},
    "noslip1": {"scene": {"noslip_iterations": 1}},
    "noslip0": {"scene": {"noslip_iterations": 0}},
    "tol1e-6": {"opt": {"tolerance": 1e-6}},
    "iter20": {"opt": {"iterations": 20, "ls_iterations": 10}},
    "dt2.5ms": {"scene": {"timestep": 0.0025}},
    "dt5ms": {"scene": {"timestep": 0.005}},
    "dt2.5ms+noslip1": {"scene": {"timestep": 0.0025, "noslip_iterations": 1}},
    "sparse": {"opt": {"jacobian": 1}},  # mjJAC_SPARSE (auto picks dense for nv = 46)
    "pyramidal": {"scene": {"cone": "pyramidal"}},
    "implicitfast": {"opt": {"integrator": 3}},  # mjINT_IMPLICITFAST
}


def _apply(variant: dict) -> None:
    """Patch this process's scene defaults / compiled model options."""
    import naograsp.experiment.trial as trial
    import naograsp.sim.world as world
    from naograsp.sim.scene import SceneConfig

    if variant.get("scene"):
        trial.SceneConfig = functools.partial(SceneConfig, **variant["scene"])
    if variant.get("opt"):
        build = world.build_model

        def build_model(cfg):
            m = build(cfg)
            for k, v in variant["opt"].items():
                setattr(m.opt, k, v)
            return m

        world.build_model = build_model


def _specs(positions: int, repeats: int):
    from naograsp.experiment.config import load_config
    from naograsp.experiment.studies import compare_gains_config, gain_specs, sweep_specs
    from naograsp.paths import CONFIGS_DIR

    vt = sweep_specs(load_config(CONFIGS_DIR / "paper000.toml"), positions=positions, seed=0)
    gains = compare_gains_config(load_config(CONFIGS_DIR / "paper001.toml"))
    mbt = gain_specs(gains, repeats=repeats)
    # the first `repeats` trials of each gain (gain_specs lists them gain by gain)
    return list(vt), list(mbt)


def run_variant(name: str, positions: int, repeats: int) -> dict:
    import naograsp  # noqa: F401  (MUJOCO_GL for headless machines)

    _apply(VARIANTS[name])
    from naograsp.experiment import studies

    vt, mbt = _specs(positions, repeats)
    rows = []
    for spec in vt + mbt:
        t0 = time.perf_counter()
        rec = studies.run_trial_spec(spec)
        rows.append(
            {
                "trial": spec.trial_id,
                "method": rec.get("method"),
                "gain": rec.get("gain"),
                "outcome": rec.get("outcome"),
                "sim_time_s": rec.get("sim_time_s"),
                "physics_wall_s": rec.get("physics_wall_s"),
                "run_wall_s": time.perf_counter() - t0,
                "converge_time_s": rec.get("converge_time_s"),
                "cube_lift_m": rec.get("cube_lift_m"),
            }
        )
    return {"variant": name, "settings": VARIANTS[name], "rows": rows}


def summarise(results: list[dict]) -> None:
    base = {r["trial"]: r for r in results[0]["rows"]}
    print(
        f"{'variant':18s} {'phys ms/sim s':>13s} {'us/step':>8s} {'outcome changes':>16s}"
        f" {'mbt conv. dt (s, median |diff|)':>32s}"
    )
    for res in results:
        from naograsp.sim.scene import SceneConfig

        dt = res["settings"].get("scene", {}).get("timestep", SceneConfig().timestep)
        phys = sum(r["physics_wall_s"] or 0.0 for r in res["rows"])
        sim = sum(r["sim_time_s"] or 0.0 for r in res["rows"])
        changed = [r["trial"] for r in res["rows"] if r["outcome"] != base[r["trial"]]["outcome"]]
        diffs = []
        for r in res["rows"]:
            b = base[r["trial"]]
            if isinstance(r["converge_time_s"], dict) and isinstance(b["converge_time_s"], dict):
                for k, v in r["converge_time_s"].items():
                    w = b["converge_time_s"].get(k)
                    if v is not None and w is not None:
                        diffs.append(abs(v - w))
        conv = f"{statistics.median(diffs):.2f}" if diffs else "-"
        print(
            f"{res['variant']:18s} {1e3 * phys / sim:13.1f} {1e6 * phys / (sim / dt):8.1f}"
            f" {len(changed):6d} of {len(res['rows']):<6d} {conv:>32s}"
        )
        for t in changed:
            print(
                f"{'':20s}{t}: {base[t]['outcome']} -> "
                f"{next(r['outcome'] for r in res['rows'] if r['trial'] == t)}"
            )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--positions", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--variant", help=argparse.SUPPRESS)  # one variant, in this process
    ap.add_argument("--out", default=None, help="write all results as JSON")
    a = ap.parse_args()
    if a.variant:
        print(json.dumps(run_variant(a.variant, a.positions, a.repeats)))
        return
    names = a.variants.split(",")
    if names[0] != "base":
        names.insert(0, "base")
    results = []
    for name in names:
        cmd = [sys.executable, __file__, "--variant", name, "--positions", str(a.positions)]
        cmd += ["--repeats", str(a.repeats)]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        results.append(json.loads(out.strip().splitlines()[-1]))
        print(f"{name}: done", file=sys.stderr)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(results, f, indent=1)
    summarise(results)


if __name__ == "__main__":
    main()
