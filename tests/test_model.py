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
    coupling = float(re.search(r"by ([\d.]+) × Hand", sec).group(1))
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


def _facts_digit_table() -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """The facts sheet's URDF digit joints: name -> (parent, xyz, rpy)."""
    text = _facts_text()
    sec = text[text.index("## Hand") :]
    out = {}
    for line in sec.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and re.match(r"^R(Finger|Thumb)\d+$", cells[0]):
            num = lambda c: np.array([float(v.replace("−", "-")) for v in c.split(",")])  # noqa: E731
            out[cells[0]] = (cells[1], num(cells[2]), num(cells[3]))
    return out


def _urdf_tip(table, chain: list[str], hand: float, mimic: float, tip: float) -> np.ndarray:
    """Wrist-frame tip of a digit by URDF forward kinematics: T = Trans(xyz) Rz Ry Rx (rpy)
    Rot_z(mimic x hand) per joint (an implementation of its own, not the generator's)."""

    def rot(axis: int, a: float) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        R = np.eye(3)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R

    T = np.eye(4)
    for name in chain:
        _, xyz, (r, p, y) = table[name]
        A = np.eye(4)
        A[:3, :3] = rot(2, y) @ rot(1, p) @ rot(0, r) @ rot(2, mimic * hand)
        A[:3, 3] = xyz
        T = T @ A
    return (T @ np.array([tip, 0, 0, 1.0]))[:3]


def test_facts_sheet_hand_is_the_urdf_and_its_quoted_kinematics():
    """The facts sheet's joint table (SoftBank's URDF) gives, by URDF forward kinematics, the
    open and closed tip positions the sheet quotes, the 60 deg thumb and the straight fingers."""
    t = _facts_digit_table()
    assert len(t) == 8 and t["RFinger12"][0] == "RFinger11_link"
    tip = 0.015
    f1 = ["RFinger11", "RFinger12", "RFinger13"]
    th = ["RThumb1", "RThumb2"]
    np.testing.assert_allclose(
        _urdf_tip(t, f1, 1.0, 0.999899, tip) * 1e3, [112.8, 11.6, -3.0], atol=0.06
    )
    np.testing.assert_allclose(
        _urdf_tip(t, f1, 0.0, 0.999899, tip) * 1e3, [56.0, 16.3, -29.9], atol=0.06
    )
    np.testing.assert_allclose(
        _urdf_tip(t, th, 1.0, 0.999899, tip) * 1e3, [63.6, 0.0, -51.8], atol=0.06
    )
    np.testing.assert_allclose(
        _urdf_tip(t, th, 0.0, 0.999899, tip) * 1e3, [72.0, 0.0, -14.8], atol=0.06
    )
    d = _urdf_tip(t, th, 1.0, 0.999899, tip) - _urdf_tip(t, th, 1.0, 0.999899, 0.0)
    assert np.degrees(np.arctan2(-d[2], d[0])) == pytest.approx(60.0, abs=0.05)


@pytest.mark.parametrize("hand", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("side", ["R", "L"])
def test_model_digits_follow_the_urdf_joint_by_joint(hand, side):
    """nao.xml's finger and thumb tips (MuJoCo's forward kinematics, the finger joints at the
    model's coupling x Hand) at the URDF's positions (the facts table + 15 mm tips), both hands;
    the model's thumb turns by Hand, the URDF's by 0.999899 Hand (1e-4 rad at most)."""
    t = _facts_digit_table()
    m = mujoco.MjModel.from_xml_path(
        str(Path(__file__).resolve().parents[1] / "scenes" / "nao.xml")
    )
    d = mujoco.MjData(m)
    from naograsp.robot.nao_model import HAND_COUPLING, hand_joint_names

    for j in hand_joint_names(side):
        d.qpos[m.jnt_qposadr[m.joint(j).id]] = hand if j.endswith("Hand") else HAND_COUPLING * hand
    mujoco.mj_kinematics(m, d)
    wb = m.body(f"{side.lower()}_wrist").id
    R, p = d.xmat[wb].reshape(3, 3), d.xpos[wb]
    chains = {
        "Finger1": ["RFinger11", "RFinger12", "RFinger13"],
        "Finger2": ["RFinger21", "RFinger22", "RFinger23"],
        "Thumb": ["RThumb1", "RThumb2"],
    }
    for name, chain in chains.items():
        want = _urdf_tip(t, chain, hand, 0.999899, 0.015)
        got = R.T @ (d.site_xpos[m.site(f"{side}{name}_tip").id] - p)
        np.testing.assert_allclose(got, want, atol=1e-5)
