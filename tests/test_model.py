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
    fingers = 2 * (2 * 3 + 2) * 0.002  # the phalanx links (chosen, not in the facts) are extra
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


def _facts_hand() -> dict[str, float]:
    """The hand's numbers from the facts sheet's "Hand" section (mm -> m)."""
    text = _facts_text()
    sec = text[text.index("## Hand") :]
    sec = sec[: sec.index("\n## ", 4)]
    pitch = float(re.search(r"Phalanx pitch ([\d.]+) mm", sec).group(1)) / 1000
    tip = float(re.search(r"choose ~([\d.]+) mm", sec).group(1)) / 1000
    n_finger = int(re.search(r"two (\d)-phalanx fingers", sec).group(1))
    n_thumb = int(re.search(r"a (\d)-phalanx thumb", sec).group(1))
    coupling = float(re.search(r"about ([\d.]+) × Hand", sec).group(1))
    return dict(pitch=pitch, tip=tip, n_finger=n_finger, n_thumb=n_thumb, coupling=coupling)


def _chain_length(m: mujoco.MjModel, first_body: str, tip_site: str) -> tuple[int, float]:
    """(number of hinge joints, joint-to-joint pitches + tip) along a finger's body chain."""
    b = m.body(first_body).id
    n, length = 0, 0.0
    while True:
        n += int(m.body_jntnum[b])
        children = [c for c in range(m.nbody) if m.body_parentid[c] == b and c != b]
        if not children:
            break
        (b,) = children
        length += float(np.linalg.norm(m.body_pos[b]))
    assert m.site_bodyid[m.site(tip_site).id] == b
    return n, length + float(np.linalg.norm(m.site_pos[m.site(tip_site).id]))


@pytest.mark.parametrize("side", ["R", "L"])
def test_fingers_and_thumb_have_the_facts_sheet_phalanges(side):
    """Finger = 3 phalanges (2 pitches of 14.4 mm + ~15 mm tip = 43.8 mm), thumb = 2 phalanges
    (14.4 + 15 = 29.4 mm); every finger joint coupled to Hand by ~1.0 (facts sheet, "Hand")."""
    f = _facts_hand()
    m = mujoco.MjModel.from_xml_path(
        str(Path(__file__).resolve().parents[1] / "scenes" / "nao.xml")
    )
    for k in (1, 2):
        n, length = _chain_length(m, f"{side}Finger{k}1", f"{side}Finger{k}_tip")
        assert n == f["n_finger"]
        assert length == pytest.approx((f["n_finger"] - 1) * f["pitch"] + f["tip"], abs=1e-6)
    n, length = _chain_length(m, f"{side}Thumb1", f"{side}Thumb_tip")
    assert n == f["n_thumb"]
    assert length == pytest.approx((f["n_thumb"] - 1) * f["pitch"] + f["tip"], abs=1e-6)
    hand = m.joint(f"{side}Hand").id
    coupled = [i for i in range(m.neq) if m.eq_obj2id[i] == hand and m.eq_type[i] == 2]
    assert len(coupled) == 2 * f["n_finger"] + f["n_thumb"] - 1  # every other hand joint
    for i in coupled:
        assert m.eq_data[i, 1] == pytest.approx(f["coupling"])


def test_kinematics_reads_the_facts_hand_coupling_from_the_model_file(kin):
    """The kinematics takes the hand coupling from nao.xml (not from naograsp.robot: it sits
    below it): the same joints and ratio as the facts module, applied by full_configuration."""
    from naograsp.kinematics.model import hand_couplings
    from naograsp.paths import NAO_XML
    from naograsp.robot.nao_model import HAND_COUPLING, hand_joint_names

    f = _facts_hand()
    couplings = hand_couplings(NAO_XML)
    assert sorted(couplings) == ["LHand", "RHand"]
    for s in "LR":
        followers, ratio = couplings[f"{s}Hand"]
        assert followers == hand_joint_names(s)[1:]
        assert len(followers) == 2 * f["n_finger"] + f["n_thumb"] - 1
        assert ratio == HAND_COUPLING == pytest.approx(f["coupling"])
    q = kin.full_configuration(("RHand", "LHipYawPitch"), np.array([0.7, -0.2]))
    for j in hand_joint_names("R")[1:]:
        assert q[kin.index((j,))[0]] == pytest.approx(0.7 * f["coupling"])
    assert q[kin.index(("RHipYawPitch",))[0]] == -0.2
    assert not q[kin.index(hand_joint_names("L"))].any()  # LHand not read: left fingers stay 0


def test_lazy_frame_placements_are_update_frame_placements():
    """Frames placed on demand after ``update`` (and by ``jacobian``) are exactly what
    ``pin.updateFramePlacements`` gives."""
    import collections

    import pinocchio as pin

    from naograsp.kinematics.model import NaoKinematics

    kin = NaoKinematics()  # (not the shared fixture: this test leaves it anywhere)

    cnt = collections.Counter(kin.model.frames[i].name for i in range(kin.model.nframes))
    names = [n for n, c in cnt.items() if c == 1 and n != "universe"]
    rng = np.random.default_rng(13)
    for _ in range(100):
        q = rng.uniform(kin.lower, kin.upper)
        kin.update(q)
        f = names[rng.integers(len(names))]
        kin.jacobian(f, ("RShoulderPitch", "RWristYaw"), local=bool(rng.integers(2)))
        got = {g: kin.pose(g) for g in [*rng.choice(names, 5), f]}
        data = kin.model.createData()
        pin.computeJointJacobians(kin.model, data, q)
        pin.updateFramePlacements(kin.model, data)
        for g, T in got.items():
            assert np.array_equal(T, data.oMf[kin.frame_id(g)].homogeneous)


def test_generator_writes_the_committed_model_file():
    """naograsp.modelgen.nao_xml regenerates the shipped scenes/nao.xml byte for byte (its
    facts and choices are the committed model's)."""
    from naograsp.modelgen.nao_xml import build
    from naograsp.paths import NAO_XML

    assert build() == NAO_XML.read_text()
