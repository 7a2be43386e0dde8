"""Build hook: ship the checkout's top-level missions/, obstacles/ and systemd/ inside the package.

They stay where they are in the repository (the project's known layout); at build time they are
copied into the wheel as package data `arrt_mav/_data/<folder>/`, where `arrt_mav.resources`
finds them with importlib.resources. Everything else is in pyproject.toml.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

DATA_FOLDERS = ("missions", "obstacles", "systemd")
DATA_SUFFIXES = (".yaml", ".yml", ".service")


class BuildPyWithData(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the checkout's folders themselves (arrt_mav/resources.py)
        root = Path(__file__).resolve().parent
        for folder in DATA_FOLDERS:
            for source in sorted((root / folder).glob("*")):
                if source.is_file() and source.suffix in DATA_SUFFIXES:
                    target = Path(self.build_lib) / "arrt_mav" / "_data" / folder / source.name
                    self.mkpath(str(target.parent))
                    self.copy_file(str(source), str(target))


setup(cmdclass={"build_py": BuildPyWithData})
