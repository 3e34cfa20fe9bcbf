"""Where the project's data folders (models/, scenarios/) are found."""

from __future__ import annotations

from pathlib import Path

from uuvsim.errors import UserError

ROOT = Path(__file__).resolve().parent.parent


def data_dir(name: str) -> Path:
    """Return the project's ``models`` or ``scenarios`` folder.

    The folders sit beside the ``uuvsim`` package, so uuvsim is installed editable
    (``pip install -e .``) from a checkout.
    """
    path = ROOT / name
    if not path.is_dir():
        raise UserError(
            f"{path}: folder not found; install uuvsim from a checkout with 'pip install -e .'"
        )
    return path


def vehicle_models() -> list[str]:
    """Names of the vehicle models: the folders ``models/<name>/`` holding ``<name>.xml``."""
    return sorted(p.name for p in data_dir("models").iterdir() if (p / f"{p.name}.xml").is_file())
