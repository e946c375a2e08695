"""The package list, found rather than written out (the rest of the metadata is in pyproject.toml).

``tbz_drake`` and every subpackage under it are found; ``models/`` is added as the package
``tbz_drake_models`` (``tool.setuptools.package-dir``), so a plain ``pip install .`` has the models too.
"""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["tbz_drake", "tbz_drake.*"]), "tbz_drake_models"])
