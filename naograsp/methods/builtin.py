"""The two built-in methods as plugins of the ``naograsp.methods`` entry-point group
(``pyproject.toml``), through the same hooks any plugin may use (naograsp.methods.registry):
``load_config(section)``, ``create(config, settings)``, and what the experiments ask a method
(``config_spec``, ``head_pose``, ``reach_geometry``, ``options``, ``comparison_section``)."""

from __future__ import annotations

from typing import Any


class VirtualThumbPlugin:
    """``virtual-thumb``: paper 000's virtual-thumb 2D servo; config section ``[virtual_thumb]``."""

    name = "virtual-thumb"

    @staticmethod
    def head_pose(config) -> tuple[float, float]:
        """It finds the cube from its configured head pose (paper 000)."""
        return (config.head_yaw, config.head_pitch)

    @staticmethod
    def reach_geometry(config, cube_size: float):
        """The pincer's grasp point and the heights its grasp passes through (servo, grasp)."""
        return config.grasp_point, (config.servo_height_m, config.grasp_height_m)

    trial_options = frozenset({"oracle"})  # no gain law: --gain is refused with it

    @staticmethod
    def overlay_legend():
        """The marks on its annotated camera frames (a legend for the saved frames)."""
        from naograsp.perception.overlay import VIRTUAL_THUMB_LEGEND

        return VIRTUAL_THUMB_LEGEND

    @staticmethod
    def config_spec():
        """Its section's fields and ranges (``methods.virtual_thumb.config``)."""
        from naograsp.methods.virtual_thumb.config import CONFIG_SPEC

        return CONFIG_SPEC

    @staticmethod
    def load_config(section: dict[str, Any]):
        from naograsp.methods.virtual_thumb import VirtualThumbConfig

        return VirtualThumbConfig(**section)

    @staticmethod
    def create(config, settings):
        from naograsp.methods.virtual_thumb import VirtualThumbMethod

        return VirtualThumbMethod(config)


class MbtPlugin:
    """``mbt``: paper 001's model-based 3D servo; config section ``[mbt]`` (over
    configs/mbt.toml), gain law from the trial's ``gain``."""

    name = "mbt"

    @staticmethod
    def head_pose(config) -> None:
        """It looks from the start posture (its start head is a start joint, ``start_joints``)."""
        return None

    @staticmethod
    def reach_geometry(config, cube_size: float):
        """The grasp point in the gripper and the heights of its pre-grasp and grasp poses (the
        cube centre raised by ``height_offset_m``, and that plus ``pregrasp_height_m``)."""
        g = config.grasp
        h = cube_size / 2 + g.height_offset_m
        return g.grasp_point_in_gripper, (h + g.pregrasp_height_m, h)

    trial_options = frozenset({"gain", "oracle", "init"})

    @staticmethod
    def overlay_legend():
        """The marks on its annotated camera frames (a legend for the saved frames)."""
        from naograsp.methods.mbt.perception import OVERLAY_LEGEND

        return OVERLAY_LEGEND

    @staticmethod
    def comparison_section(section: dict[str, Any]) -> dict[str, Any]:
        """Its start head looks at the default cube only; on the comparison's region it starts
        from ``COMPARISON_HEAD`` (``methods.mbt.config``), unless the section sets its own."""
        from naograsp.methods.mbt.config import COMPARISON_HEAD

        servo = section.get("servo", {})
        if "start_head_rad" in servo:
            return section
        return {**section, "servo": {**servo, "start_head_rad": list(COMPARISON_HEAD)}}

    @staticmethod
    def config_spec():
        """Its section's fields and ranges, merged over configs/mbt.toml (``methods.mbt.config``)."""
        from naograsp.methods.mbt.config import CONFIG_SPEC

        return CONFIG_SPEC

    @staticmethod
    def load_config(section: dict[str, Any]):
        from naograsp.methods.mbt import MbtConfig

        return MbtConfig.from_dict(section) if section else MbtConfig.default()

    @staticmethod
    def create(config, settings):
        from naograsp.methods.mbt import MbtMethod

        return MbtMethod(config, settings.gain)
