"""The wheel carries static/ and robot_templates/ inside the package (as app/_data/), so an
installed service needs no source tree; everything else is declared in pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

SHIPPED = ("static", "robot_templates")


class BuildWithData(build_py):
    """build_py, then the shipped folders copied next to the code."""

    def run(self) -> None:
        super().run()
        if self.editable_mode:  # an editable install reads them from the checkout
            return
        for name in SHIPPED:
            shutil.copytree(name, Path(self.build_lib) / "app" / "_data" / name,
                            dirs_exist_ok=True)


setup(cmdclass={"build_py": BuildWithData})
