"""ament_python data package: installs config/, urdf/ and security/ under share/hardware_config."""

from pathlib import Path

from setuptools import setup

PACKAGE = "hardware_config"
HERE = Path(__file__).resolve().parent


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries that reproduce ``folder`` under share/<package>/."""
    entries: dict[str, list[str]] = {}
    for path in sorted((HERE / folder).rglob("*")):
        if path.is_file():
            rel = path.relative_to(HERE)
            entries.setdefault(f"share/{PACKAGE}/{rel.parent}", []).append(str(rel))
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *tree("config"),
        *tree("urdf"),
        *tree("security"),
    ],
    zip_safe=True,
    description="Causeway hardware configuration (data only).",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},  # colcon test runs test/ with pytest
)
