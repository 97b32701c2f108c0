"""Locations of the files shipped with the project."""

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
ROOT_DIR = PACKAGE_DIR.parent
SCENES_DIR = ROOT_DIR / "scenes"
CONFIGS_DIR = ROOT_DIR / "configs"
NAO_XML = SCENES_DIR / "nao.xml"
