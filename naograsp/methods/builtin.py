"""The two built-in methods as plugins of the ``naograsp.methods`` entry-point group
(``pyproject.toml``), through the same hooks any plugin may use (naograsp.methods.registry):
``load_config(section)`` and ``create(config, settings)``."""

from __future__ import annotations

from typing import Any


class VirtualThumbPlugin:
    """``virtual-thumb``: paper 000's virtual-thumb 2D servo; config section ``[virtual_thumb]``."""

    name = "virtual-thumb"
    trial_options = frozenset({"oracle"})  # no gain law: --gain is refused with it

    @staticmethod
    def overlay_legend():
        """The marks on its annotated camera frames (a legend for the saved frames)."""
        from naograsp.perception.overlay import VIRTUAL_THUMB_LEGEND

        return VIRTUAL_THUMB_LEGEND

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
    trial_options = frozenset({"gain", "oracle"})

    @staticmethod
    def overlay_legend():
        """The marks on its annotated camera frames (a legend for the saved frames)."""
        from naograsp.methods.mbt.perception import OVERLAY_LEGEND

        return OVERLAY_LEGEND

    @staticmethod
    def load_config(section: dict[str, Any]):
        from naograsp.methods.mbt import MbtConfig

        return MbtConfig.from_dict(section) if section else MbtConfig.default()

    @staticmethod
    def create(config, settings):
        from naograsp.methods.mbt import MbtMethod

        return MbtMethod(config, settings.gain)
