"""Tests for the kinds of bug that survived every other test (issue 22, item 13): the mbt's pose
gate on each of its limits, the bounds of every config field at both ends, a resume that keeps
a record lacking or changing a parameter, and the table-plane error against the truth."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from cli_run import cli, stub_reach

from naograsp.methods.mbt import MbtConfig, MbtMethod
from naograsp.methods.mbt.perception import Perception

# ------------------------------------------------------------------ the mbt's pose gate

SERVO = MbtConfig.default().servo  # gate_m 0.01 m, gate_deg 10 deg (configs/mbt.toml)


def _rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(dx: float = 0.0, deg: float = 0.0, base: np.ndarray | None = None) -> np.ndarray:
    """``base`` moved by dx along an oblique unit axis and turned by deg about z."""
    base = np.eye(4) if base is None else base
    T = base.copy()
    T[:3, 3] += dx * np.array([2.0, -1.0, 2.0]) / 3.0
    T[:3, :3] = _rot_z(deg) @ base[:3, :3]
    return T


def _gated(T_new, ref, *, ok=True, confirmed=True, servo=True, T_ref=None) -> bool:
    perception = SimpleNamespace(
        cfg=SimpleNamespace(servo=SERVO),
        st=SimpleNamespace(confirmed_once=confirmed, T_to=ref, T_ref=T_ref),
    )
    return Perception._gated(perception, SimpleNamespace(ok=ok), T_new, servo)


REF = _pose(0.03, 20.0, base=np.eye(4))  # any reference pose (not the identity)
M, D = SERVO.gate_m, SERVO.gate_deg


@pytest.mark.parametrize(
    "dx,deg,gated",
    [
        (0.0, 0.0, False),
        (0.99 * M, 0.0, False),  # the translation limit alone, just inside
        (1.01 * M, 0.0, True),  # ... just outside: gated although the rotation is exact
        (0.0, 0.99 * D, False),  # the rotation limit alone, just inside
        (0.0, 1.01 * D, True),  # ... just outside: gated although the translation is exact
        (0.99 * M, 0.99 * D, False),
        (1.01 * M, 1.01 * D, True),
    ],
)
def test_the_pose_gate_rejects_a_pose_beyond_either_limit_alone(dx, deg, gated):
    assert _gated(_pose(dx, deg, base=REF), REF) is gated


def test_the_pose_gate_applies_only_to_confirmed_servo_frames_and_uses_the_grasp_reference():
    far = _pose(5 * M, 0.0, base=REF)
    assert not _gated(far, REF, ok=False)  # a failed estimate is not confirmed anyway
    assert not _gated(far, REF, confirmed=False)  # before the first confirmation: nothing to hold
    assert not _gated(far, REF, servo=False)  # close / lift: the cube moves with the hand
    # in grasp the reference is the pose at the end of pre-grasp (T_ref), not the last one
    assert _gated(REF, far, T_ref=_pose(3 * M, 0.0, base=REF))
    assert not _gated(far, REF, T_ref=far)


class _Drifting:
    """The oracle pose source, with the estimate jumping by a fixed offset (camera frame) from
    t_jump on: a tracker that has latched onto the hand."""

    label, needs_image = "oracle", False

    def __init__(self, inner, robot, offset: np.ndarray, t_jump: float) -> None:
        self.inner, self.robot, self.offset, self.t_jump = inner, robot, offset, t_jump

    def start(self, image):
        return self.inner.start(image)

    def update(self, image, hint=None, restart=False):
        est = self.inner.update(image, hint, restart)
        if self.robot.time < self.t_jump:
            return est
        cMo = est.cMo.copy()
        cMo[:3, 3] += self.offset[:3, 3]
        cMo[:3, :3] = self.offset[:3, :3] @ cMo[:3, :3]
        return type(est)(cMo=cMo, ok=True)

    def draw(self, image, est):
        return self.inner.draw(image, est)

    def stats(self):
        return self.inner.stats()


class _DriftingMbt(MbtMethod):
    def __init__(self, offset: np.ndarray, t_jump: float) -> None:
        super().__init__()
        self.offset, self.t_jump = offset, t_jump

    def pose_source(self, robot, ctx):
        return _Drifting(super().pose_source(robot, ctx), robot, self.offset, self.t_jump)


T_JUMP = 1.0  # s: pre-grasp, after the first confirmation (the default trial's starts at 0)


@pytest.mark.parametrize(
    "offset",
    [_pose(3 * M, 0.0), _pose(0.0, 3 * D)],
    ids=["translation-only", "rotation-only"],
)
def test_a_jumping_pose_is_never_acted_on(offset):
    """Closed loop (oracle perception + a jump): the cube pose the tasks act on (the trace's
    cube_t*, torso frame) stays where the cube is; the jumped estimates are all gated."""
    from naograsp.experiment.trial import TrialSettings, run_trial

    settings = TrialSettings(method="mbt", perception="oracle", sim_time_budget_s=3.0)
    out = run_trial(settings, method=_DriftingMbt(offset, T_JUMP), keep_frames=False)
    rec, rows = out.record, out.trace.rows
    assert rec.get("error") is None, rec.get("error")
    after = [r for r in rows if "gated" in r and r["t"] >= T_JUMP and r["phase"] == "pregrasp"]
    assert after and all(r["gated"] and not r["confirmed"] for r in after)
    acted = np.array([[r["cube_tx"], r["cube_ty"], r["cube_tz"]] for r in after])
    before = next(r for r in reversed(rows) if "gated" in r and r["t"] < T_JUMP)
    held = np.array([before["cube_tx"], before["cube_ty"], before["cube_tz"]])
    assert np.abs(acted - held).max() < 1e-9  # the last confirmed pose, held
    assert rec["outcome"] == "lost_target"  # coasting too long on a pose it cannot confirm


# ------------------------------------------------------------------ bounds of every config field

# The documented physical range of every bounded field of [scene], [trial] and [campaign]
# (README "Configuration" and the reasons in experiment/config.py), written here independently
# of the models: (low, low inclusive, high, high inclusive).
EXPECTED_BOUNDS = {
    "scene.table_height": (0.155, True, 0.25, True),  # above the seated knees (14.7 cm) ... 25 cm
    "scene.table_tilt_deg": (-15.0, True, 15.0, True),  # the foam cube still rests at 15 deg
    "scene.cube_size": (0.015, True, 0.045, True),  # must fit the open hand
    "scene.cube_mass": (0.0, False, 0.3, True),  # Nao carries up to 300 g
    "scene.cube_friction": (0.0, False, 3.0, True),
    "trial.cube_yaw_deg": (-180.0, True, 180.0, True),
    "trial.seed": (0, True, 2**63 - 1, True),  # numpy's default_rng
    "trial.sim_time_budget_s": (0.0, False, 600.0, True),
    "trial.hold_s": (0.0, True, 10.0, True),
    "trial.lift_success_m": (0.0, False, 0.05, True),
    "campaign.positions": (1, True, 10000, True),
    "campaign.repeats": (1, True, 1000, True),
}


def _constraints(metadata) -> dict[str, float]:
    out = {}
    for m in metadata:
        for k in ("ge", "gt", "le", "lt"):
            if getattr(m, k, None) is not None:
                out[k] = getattr(m, k)
        out.update(_constraints(getattr(m, "metadata", ())))  # a FieldInfo inside Annotated
    return out


def _element(annotation):
    """(constraints, scalar type, is a sequence) of an annotation: a scalar, a tuple of them or
    an optional one."""
    import typing

    args = [a for a in typing.get_args(annotation) if a is not type(None) and a is not Ellipsis]
    if typing.get_origin(annotation) is typing.Annotated:
        base, *meta = typing.get_args(annotation)
        c, tp, seq = _element(base)
        return {**c, **_constraints(meta)}, tp, seq
    if typing.get_origin(annotation) in (tuple, list) and args:
        c, tp, _ = _element(args[0])
        return c, tp, True
    if typing.get_origin(annotation) in (typing.Union, __import__("types").UnionType) and args:
        return _element(args[0])
    return {}, annotation, False


def bounded_fields(model, prefix: str = "") -> dict[str, tuple[dict, type, bool]]:
    """Every field of a pydantic model (nested models included) with a numeric range:
    {dotted path: (constraints, int | float, element-wise on a sequence)}."""
    from pydantic import BaseModel

    out = {}
    for name, f in model.model_fields.items():
        ann = f.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            out.update(bounded_fields(ann, f"{prefix}{name}."))
            continue
        c, tp, seq = _element(ann)
        c = {**c, **_constraints(f.metadata)}
        if c and tp in (int, float):
            out[prefix + name] = (c, tp, seq)
    return out


def _cases(c: dict, tp: type) -> list[tuple[str, float, bool]]:
    """(which end, value, valid): just inside and just outside each end of the range."""
    out = []
    for lo_key, hi_key, sign in (("ge", "gt", -1), ("le", "lt", +1)):
        b = c.get(lo_key, c.get(hi_key))
        if b is None:
            continue
        step = 1 if tp is int else max(1e-6, 1e-6 * abs(b))
        inclusive = lo_key in c
        end = "low" if sign < 0 else "high"
        inside = b if inclusive else b - sign * step
        outside = b + sign * step if inclusive else b
        out += [(f"{end} inside", inside, True), (f"{end} outside", outside, False)]
    return out


def _documented(path: str) -> dict[str, float]:
    lo, lo_inc, hi, hi_inc = EXPECTED_BOUNDS[path]
    return {"ge" if lo_inc else "gt": lo, "le" if hi_inc else "lt": hi}


TOP_LEVEL = ("scene", "trial", "campaign")


def _top_level_fields() -> dict[str, tuple[dict, type, bool]]:
    from naograsp.experiment.config import CampaignSection, SceneSection, TrialSection

    models = dict(zip(TOP_LEVEL, (SceneSection, TrialSection, CampaignSection), strict=True))
    return {
        f"{section}.{name}": spec
        for section, model in models.items()
        for name, spec in bounded_fields(model).items()
    }


def _top_level_cases():
    """Generated from the models' bounded fields, at the documented ends (EXPECTED_BOUNDS)."""
    for path, (_, tp, seq) in _top_level_fields().items():
        if path not in EXPECTED_BOUNDS:
            continue  # test_every_bounded_top_level_field_has_a_documented_range fails instead
        for end, v, ok in _cases(_documented(path), tp):
            yield pytest.param(path, tp, seq, v, ok, id=f"{path}-{end}")


def test_every_bounded_top_level_field_has_a_documented_range():
    fields = _top_level_fields()
    assert set(fields) == set(EXPECTED_BOUNDS)
    for path, (c, _, _) in fields.items():
        assert c == _documented(path), path  # the model's range is the documented one


@pytest.mark.parametrize("path,tp,seq,value,valid", list(_top_level_cases()))
def test_top_level_bounds_inside_and_outside_both_ends(path, tp, seq, value, valid):
    """Through the loader of every config file; at the documented ends, not the model's own, so
    that a bound typed wrong in the model (-150 for -15) lets the just-outside value through."""
    from naograsp.experiment.config import ConfigError, load_config

    section, key = path.split(".")
    v = tp(value)
    over = {section: {key: [v, 0.0] if seq else v}}
    if valid:
        load_config(None, over)
    else:
        with pytest.raises(ConfigError, match=path.replace(".", r"\.")):
            load_config(None, over)


def _method_models():
    import tomllib

    from naograsp.experiment import method_sections as ms
    from naograsp.methods.mbt.config import DEFAULT_TOML

    mbt_base = tomllib.loads(DEFAULT_TOML.read_text())  # the [mbt] model checks the merged file
    return {
        "virtual_thumb": (ms.method_model("virtual-thumb"), {}),
        "mbt": (ms.method_model("mbt"), mbt_base),
    }


def _default_at(model, path: list[str]):
    for name in path[:-1]:
        model = model.model_fields[name].annotation
    f = model.model_fields[path[-1]]
    return f.get_default(call_default_factory=True)


def _method_cases():
    for section, (model, _) in _method_models().items():
        for path, (c, tp, seq) in bounded_fields(model).items():
            for end, v, ok in _cases(c, tp):
                yield pytest.param(section, path, tp, seq, v, ok, id=f"{section}.{path}-{end}")


@pytest.mark.parametrize("section,path,tp,seq,value,valid", list(_method_cases()))
def test_method_section_bounds_inside_and_outside_both_ends(section, path, tp, seq, value, valid):
    """Every bounded field of [virtual_thumb] and [mbt] (generated from the models, nested
    sections and each element of a tuple included) refuses the value just outside either end of
    its range, naming the field, and takes the one just inside."""
    import copy

    from pydantic import ValidationError

    model, base = _method_models()[section]
    data = copy.deepcopy(base)
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    v = tp(value)
    if seq:
        default = node.get(keys[-1], _default_at(model, keys))
        n = len(default) if isinstance(default, list | tuple) and default else 2
        v = [v] * n
    node[keys[-1]] = v
    try:
        model.model_validate(data)
        errors = []
    except ValidationError as e:
        errors = e.errors()
    at_field = [e for e in errors if tuple(str(p) for p in e["loc"][: len(keys)]) == tuple(keys)]
    if valid:
        assert not at_field, at_field
    else:
        assert at_field, (path, value, errors)


def test_method_section_ranges_agree_with_the_robot_they_configure():
    """The shared ranges against their sources: the 20 Hz control rate, the simulated camera's
    resolutions, the arm's joint limits (docs/nao-facts.md, via robot.nao_model)."""
    from naograsp.methods import config_spec as ms
    from naograsp.methods.mbt.config import SERVO_BOUNDS
    from naograsp.robot.interface import CONTROL_PERIOD_S, RESOLUTIONS
    from naograsp.robot.nao_model import ARM

    assert ms.RATE["le"] == pytest.approx(1.0 / CONTROL_PERIOD_S)
    assert set(ms.RESOLUTIONS) == set(RESOLUTIONS)  # a resolution the camera cannot give: refused
    limits = [lim for row in ARM for lim in (row[3], row[4])]  # left and right sides
    arm = SERVO_BOUNDS["initial_arm_angles"]
    assert (arm["ge"], arm["le"]) == (min(a for a, _ in limits), max(b for _, b in limits))


def test_a_camera_resolution_the_robot_cannot_give_is_refused(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('[virtual_thumb]\nresolution = "1280x960"\n')
    r = cli(["trial", "--config", toml, "--out", tmp_path / "t"], tmp_path)
    assert r.returncode == 2 and "virtual_thumb.resolution" in r.stderr, r.stderr


# ------------------------------------------------------------------ resume and stored records


def _engine_campaign(root):
    from naograsp.campaign import make_specs, run_campaign

    params = [{"cube_xy": [0.01 * i, -0.1], "sleep_s": 0.0} for i in range(3)]
    specs = make_specs("c", {"k": 1}, params, seed=3)
    run_campaign(root, specs, "fake_trial:run", quiet=True)
    return specs


def _edit_record(path, change):
    rec = json.loads(path.read_text())
    change(rec)
    path.write_text(json.dumps(rec))


@pytest.mark.parametrize(
    "change,needle",
    [
        (lambda r: r.pop("cube_xy"), "has no cube_xy"),
        (lambda r: r.pop("seed"), "has no seed"),
        (lambda r: r.update(cube_xy=[0.05, -0.1]), "cube_xy [0.05, -0.1] before"),
        (lambda r: r.update(repeat=1), "repeat 1 before, this campaign runs it with repeat 0 now"),
    ],
    ids=["lacks-cube_xy", "lacks-seed", "changed-cube_xy", "changed-repeat"],
)
def test_resume_refuses_a_record_that_lacks_or_changed_a_parameter(tmp_path, change, needle):
    from naograsp.campaign import CampaignError, run_campaign, store

    specs = _engine_campaign(tmp_path)
    record = store.trial_path(tmp_path, specs[1].trial_id)
    _edit_record(record, change)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    with pytest.raises(CampaignError) as e:
        run_campaign(tmp_path, specs, "fake_trial:run", quiet=True, resume=True)
    assert needle in str(e.value) and specs[1].trial_id in str(e.value)
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before


def test_resume_through_the_cli_refuses_a_record_without_its_cube(tmp_path, monkeypatch):
    stub_reach(monkeypatch)
    out = tmp_path / "s"
    args = ["sweep-grid", "--method", "method_fixtures:OpensHandWithoutSide", "--positions", 2]
    args += ["--workers", 1, "--quiet", "--out", out]
    assert cli(args, tmp_path).returncode == 0
    record = sorted((out / "trials").glob("*.json"))[0]
    _edit_record(record, lambda r: r.pop("cube_xy"))
    r = cli([*args, "--resume"], tmp_path)
    assert r.returncode == 2 and f"trial {record.stem} has no cube_xy" in r.stderr, r.stderr
    assert "cube_xy" not in json.loads(record.read_text())  # not re-run, not rewritten


# ------------------------------------------------------------------ table-plane error vs truth


def test_table_normal_error_uses_the_torso_transform_both_ways_round():
    """Hand-computed: a torso pitched 18 deg; the true normal seen from the torso is R^T n, so an
    estimate equal to it is 0 deg off and one equal to R n (the transpose missed) 36 deg off."""
    from naograsp.experiment.table_plane_study import table_normal_error_deg

    a = math.radians(18.0)
    R = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    T = np.eye(4)
    T[:3, :3] = R
    n = np.array([0.0, 0.0, 1.0])
    truth = SimpleNamespace(torso_pose=lambda: T, table_normal=lambda: n)
    assert table_normal_error_deg(R.T @ n, truth) == pytest.approx(0.0, abs=1e-6)
    assert table_normal_error_deg(R @ n, truth) == pytest.approx(36.0, abs=1e-6)


class _FeetPlaneOnly:
    """A method that only estimates the table plane from the feet (paper 000's estimate, as the
    virtual thumb does) and stops: the record's table_normal_error_deg without a grasp."""

    name = "feet-plane"
    config = None

    def run(self, robot, kin, ctx):
        from naograsp.methods.base import MethodResult
        from naograsp.perception.table_plane import estimate_table_plane

        for _ in range(20):  # 1 s to settle, as the study does
            robot.wait_cycle()
        q = kin.full_configuration(robot.joint_names, robot.get_angles())
        n, _ = estimate_table_plane(kin, q, ctx.table_height)
        return MethodResult("unreachable", extra={"table_normal_torso": [float(v) for v in n]})


@pytest.mark.parametrize("tilt", [(0.0, 0.0), (2.0, 0.0), (1.5, -2.0)])
def test_the_records_table_plane_error_is_the_tables_tilt_on_an_ideal_robot(tilt):
    """Ideal realism: the feet are exact, so the feet-parallel estimate is off by exactly the
    table's own tilt, arccos(cos a cos b) for rotations a about x then b about y (under 0.01 deg
    for a level table)."""
    from naograsp.experiment.trial import TrialSettings, run_trial
    from naograsp.sim.scene import SceneConfig, TableConfig

    scene = SceneConfig(table=TableConfig(tilt_deg=tilt))
    rec = run_trial(TrialSettings(scene=scene), method=_FeetPlaneOnly(), keep_frames=False).record
    a, b = (math.radians(t) for t in tilt)
    expected = math.degrees(math.acos(math.cos(a) * math.cos(b)))
    assert rec["table_normal_error_deg"] == pytest.approx(expected, abs=0.01)


def test_the_studys_table_plane_error_is_under_a_hundredth_of_a_degree_on_an_ideal_robot():
    from naograsp.experiment.table_plane_study import table_plane_study

    assert max(table_plane_study(2, "ideal", 0)) < 0.01


def test_table_plane_command_takes_a_profiles_effects_and_sees_only_the_tilt(tmp_path):
    """`table-plane --realism paper:tilt`: with the table's tilt the only effect the feet are
    exact, so each seed's deviation is that seed's drawn tilt, arccos(cos a cos b) (the formula
    above), to 0.01 deg; the draw is the trial runner's (``Realism(profile, seed)``)."""
    import csv

    from typer.testing import CliRunner

    from naograsp.cli import app
    from naograsp.robot.realism import Realism, get_profile
    from naograsp.sim.scene import TableConfig

    out = tmp_path / "tp.csv"
    res = CliRunner().invoke(
        app,
        ["table-plane", "--n", "3", "--seed", "4", "--realism", "paper:tilt", "--out", str(out)],
    )
    assert res.exit_code == 0, res.output
    rows = list(csv.DictReader(out.open()))
    assert [int(r["seed"]) for r in rows] == [4, 5, 6]
    for r in rows:
        tilt = Realism(get_profile("paper:tilt"), int(r["seed"])).table_tilt(TableConfig().tilt_deg)
        a, b = (math.radians(t) for t in tilt)
        expected = math.degrees(math.acos(math.cos(a) * math.cos(b)))
        assert float(r["table_normal_error_deg"]) == pytest.approx(expected, abs=0.01)
        assert expected > 1.0  # the paper profile's tilt is degrees, not noise
