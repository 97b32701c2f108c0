"""The Nao model: one MJCF, two engines, matching the facts sheet."""

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

FACTS = Path(__file__).resolve().parents[1] / "docs" / "nao-facts.md"  # in the repository


def _facts_text() -> str:
    return FACTS.read_text()


def _fact_limits() -> dict[str, tuple[float, float]]:
    """Parse the kinematic-chain table of nao-facts.md into joint -> (lo, hi), both sides."""
    out = {}
    for line in _facts_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 8 or not re.match(r"^(Head|L)[A-Za-z]+$", cells[0]) or cells[0] == "LHand":
            continue
        name = cells[0]

        def parse(cell: str):
            cell = cell.replace("−", "-")
            if cell.startswith("±"):
                v = float(cell[1:])
                return (-v, v)
            m = re.match(r"^(-?[\d.]+)\s*/\s*(-?[\d.]+)", cell)
            return (float(m.group(1)), float(m.group(2))) if m else None

        lo_hi_l = parse(cells[4])
        out[name] = lo_hi_l
        if name.startswith("L"):
            r = parse(cells[5])
            out["R" + name[1:]] = r if r is not None else lo_hi_l
    return out


def test_pinocchio_and_mujoco_agree_on_every_site(kin):
    m = mujoco.MjModel.from_xml_path(
        str(Path(__file__).resolve().parents[1] / "scenes" / "nao.xml")
    )
    d = mujoco.MjData(m)
    assert tuple(m.joint(i).name for i in range(m.njnt)) == kin.joint_names
    rng = np.random.default_rng(0)
    sites = [m.site(i).name for i in range(m.nsite)]
    assert {
        "CameraTop",
        "CameraBottom",
        "CameraTop_optical_frame",
        "CameraBottom_optical_frame",
        "r_gripper",
        "l_gripper",
        "r_sole",
        "l_sole",
        "RThumb_tip",
        "LThumb_tip",
    } <= set(sites)
    worst = 0.0
    for _ in range(120):
        q = rng.uniform(kin.lower, kin.upper)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        kin.update(q)
        for i, name in enumerate(sites):
            T = kin.pose(name)
            worst = max(worst, np.abs(T[:3, 3] - d.site_xpos[i]).max())
            worst = max(worst, np.abs(T[:3, :3] - d.site_xmat[i].reshape(3, 3)).max())
    assert worst < 1e-9


def test_joint_names_and_limits_match_facts_sheet(kin):
    facts = _fact_limits()
    assert len(facts) == 2 + 2 * 5 + 2 * 6  # head, arms, legs
    for name, (lo, hi) in facts.items():
        i = kin.index([name])[0]
        assert kin.lower[i] == pytest.approx(lo, abs=1e-6), name
        assert kin.upper[i] == pytest.approx(hi, abs=1e-6), name


def test_total_mass_matches_facts_sheet():
    m = mujoco.MjModel.from_xml_path(
        str(Path(__file__).resolve().parents[1] / "scenes" / "nao.xml")
    )
    fingers = 2 * 3 * 0.005  # the finger links (chosen, not in the facts) are extra
    assert m.body_mass.sum() - fingers == pytest.approx(5.31, abs=0.01)


def test_standing_height_of_torso_above_soles(kin):
    kin.update(np.zeros(kin.nq))
    assert -kin.pose("r_sole")[2, 3] == pytest.approx(0.333, abs=0.001)


def test_optical_frame_convention(kin):
    """Optical frame: z forward (= camera x), x right (= -camera y), y down (= -camera z)."""
    kin.update(np.zeros(kin.nq))
    R_cam = kin.pose("CameraBottom")[:3, :3]
    R_opt = kin.pose("CameraBottom_optical_frame")[:3, :3]
    np.testing.assert_allclose(R_opt[:, 2], R_cam[:, 0], atol=1e-12)
    np.testing.assert_allclose(R_opt[:, 0], -R_cam[:, 1], atol=1e-12)
    np.testing.assert_allclose(R_opt[:, 1], -R_cam[:, 2], atol=1e-12)
    # bottom camera pitched 39.7 deg down: its forward axis has z = -sin(0.6929)
    assert R_cam[2, 0] == pytest.approx(-np.sin(0.6929), abs=1e-9)
